"""The browser supervisor in viser: the scene, the overlays, the panel and the plots.

It draws what `app.supervisor.Supervisor` holds and sends what its rules allow, by
the `Actions` it is given (Zenoh in the service, recorded calls in the tests). It
computes no physics: forces, ZMP and FZMP come in the bridge's state and the
planner's preview; the geometry comes from the scene file and the URDF.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
import viser
import viser.uplot
import yourdfpy
from viser.extras import ViserUrdf

from app.errors import AppError
from app.palette import AMBER, BAR, FORCE, GHOST_BAR, GREEN, GREY, ORANGE, OUTLINE, RED, RIM, WALL
from app.supervisor import Control, Live, Preview, Supervisor, Verdict, View
from app.topview import SERIES, Balance
from app.users import Role
from planner.scene import Scene
from wire import schema

if TYPE_CHECKING:
    from planner.model import Robot
    from planner.physics import SupportCandidate

#: the camera presets, one click each: (where it is, the point it looks at), m from "the work", the point
#: where the wall meets the work plane (0, wall_y, work height). Every browser starts at the first.
#: - the work: above and in front of the wall, looking back down at the ports, the bar, the reach map and
#:   the floor overlay at the feet (through the translucent robot), all left of the panel;
#: - the side: from the robot's right, level with the work, the lean and the wall edge-on;
#: - the top: straight down, with a hair of tilt forward, so the camera's up (+y, forward) is defined.
CAMERAS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "The work": ((0.45, 1.25, 0.75), (0.0, -0.1, -0.6)),
    "Side": ((2.2, -0.2, -0.1), (0.0, -0.2, -0.45)),
    "Top": ((0.0, -0.21, 2.4), (0.0, -0.2, -1.0)),
}
CAMERA_FOV = 0.9  # rad, vertical
#: the live robot drawn translucent (the toggle's default): opacity, so the forearms at the rims and the
#: floor overlay show through it; the ghost is GHOST_RGBA's
SEE_THROUGH = 0.35
#: the live robot's one colour: viser draws a URDF's own colours (a GLB) opaque only
ROBOT_RGB = (0.75, 0.75, 0.8)
GHOST_RGBA = (0.3, 0.55, 1.0, 0.35)
#: m: a link whose points all moved less than this since its pose was last sent is not sent again:
#: under a pixel at the work camera (1.5 m away, 930 px per rad)
SHOWN_MOVE_M = 0.001
#: s between two top views on the wire: 10 a second, for the supervisor's >= 5 (issue 24)
TOP_VIEW_PERIOD_S = 0.1
TOP_VIEW_TITLE = "Balance from above (m): ZMP green, FZMP red, planned ZMP ring, preview's ZMP blue"
#: support-force arrows: metres per newton
ARROW_SCALE = 0.005
#: a support is drawn (arrow, label, lit edge) above this force: its arrow would be under 0.05 mm
SHOWN_FORCE = 0.01  # N
TRAIL = 40
#: the target gizmo's size (m); its plane handle sits at (¼, ¼) of it from the centre
GIZMO_SCALE = 0.3
PREVIEW_PERIOD_S = 0.5
#: the plots are redrawn on every PLOT_EVERY-th refresh
PLOT_EVERY = 5
#: the reach map's squares: this far under the work plane (m), and this translucent
REACH_BELOW = 0.01
REACH_OPACITY = 0.3
#: s between the panel's batch and the scene's, so viser sends them as two
BATCH_GAP_S = 0.002
FLOOR_Z = 0.002
#: segments of a port's rim
RIM_SEGMENTS = 64


@dataclass(frozen=True)
class Body:
    """The robot as the GUI draws it: its URDF, posed from q. No physics: every value is the robot file's.

    Attributes:
        urdf: the URDF file.
        joint_names: the URDF joints that q holds, in q's order.
        locked: rad, the URDF's other joints, at the values the robot file locks them at.
        base: (4, 4), where the URDF's root link stands in the world.
        package_dirs: where its package:// meshes are.
        visual: draw its visual meshes (Valkyrie's); else its collision geometry (the planar
            robot's URDF has no visual meshes).
    """

    urdf: Path
    joint_names: tuple[str, ...]
    locked: dict[str, float] = field(default_factory=dict)
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    package_dirs: tuple[Path, ...] = ()
    visual: bool = False

    @classmethod
    def of(cls, robot: Robot) -> Body:
        return cls(
            urdf=Path(robot.urdf),
            joint_names=tuple(robot.joint_names),
            locked=dict(robot.locked),
            base=np.asarray(robot.base, dtype=float),
            package_dirs=tuple(robot.package_dirs),
            visual=not robot.planar,
        )

    def mesh_file(self, fname: str) -> str:
        """A mesh's file: a package:// path in the first package dir that has it, else as yourdfpy finds it."""
        if not fname.startswith("package://"):
            return yourdfpy.filename_handler_magic(fname, dir=self.urdf.parent)
        rel = fname.removeprefix("package://")
        for d in self.package_dirs:
            if (Path(d) / rel).exists():
                return str(Path(d) / rel)
        raise AppError(f"{self.urdf.name}: mesh {fname} is in none of {[str(d) for d in self.package_dirs]}")

    def load(self) -> yourdfpy.URDF:
        """The URDF with the meshes the GUI draws."""
        meshes = dict(load_meshes=True, build_scene_graph=True) if self.visual else dict(
            load_meshes=False, build_scene_graph=False, build_collision_scene_graph=True, load_collision_meshes=True
        )  # fmt: skip
        return yourdfpy.URDF.load(str(self.urdf), filename_handler=self.mesh_file, **meshes)


class Pose:
    """q (the robot's joints) to the configuration of every actuated joint of the URDF, the locked ones at their values."""

    def __init__(self, urdf: yourdfpy.URDF, body: Body):
        names = list(urdf.actuated_joint_names)
        missing = [n for n in body.joint_names if n not in names]
        if missing:
            raise AppError(f"{body.urdf.name}: the robot's joints {missing} are not actuated joints of the URDF")
        self.cfg = np.array([body.locked.get(n, 0.0) for n in names])
        self.index = np.array([names.index(n) for n in body.joint_names], dtype=int)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        cfg = self.cfg.copy()
        cfg[self.index] = q
        return cfg


class Actions(Protocol):
    def send_goal(self, goal: schema.Goal) -> None: ...
    def approve(self, plan_id: str, digest: str, who: str) -> tuple[bool, str]: ...
    def abort(self, who: str, reason: str) -> None: ...
    def reset(self, who: str) -> None: ...
    def record(self, text: str) -> None:
        """An event for the session's record (who took control, an override): on `status`, and in the log."""
        ...


def camera(scene: Scene, work_z: float, preset: str = next(iter(CAMERAS))) -> tuple[np.ndarray, np.ndarray]:
    """m: where a camera preset puts the camera, and the point it looks at, for the work plane at work_z
    (by default the one every browser starts with, the work)."""
    work = np.array([0.0, scene.wall_y, work_z])
    eye, look = CAMERAS[preset]
    return work + eye, work + look


def moved(a: np.ndarray, b: np.ndarray, lever: float) -> float:
    """m: the most a point within `lever` m of a frame's origin moves from pose a to pose b ((4, 4) each):
    the origin's shift plus the rotation's angle times the lever."""
    cos = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return float(np.linalg.norm(b[:3, 3] - a[:3, 3]) + lever * np.arccos(np.clip(cos, -1.0, 1.0)))


@dataclass(frozen=True)
class Moves:
    """What Poser.moves found for a configuration: cfg (the URDF's actuated joints, rad or m), and the
    joint frames that moved visibly, (index, pose relative to the parent joint's, (4, 4))."""

    cfg: np.ndarray
    frames: list[tuple[int, np.ndarray]]


class Poser:
    """Poses a ViserUrdf from a configuration, sending only the joint frames that moved visibly.

    A joint frame's pose, relative to its parent's, goes to the browsers when a point of its
    subtree (within the URDF's whole extent, `lever`) would move SHOWN_MOVE_M or more since the
    pose last sent. Each frame is off by less than that, so a link at the end of a chain of n
    joints is off by less than n · SHOWN_MOVE_M, and by none once the robot stops (the last
    pose of a move is sent when it differs visibly; else it was within the tolerance already).
    `every`: send every frame at every pose, as viser's own update_cfg (the benchmark's before).
    """

    def __init__(self, urdf: ViserUrdf, every: bool = False):
        # ViserUrdf keeps its joint frames and its yourdfpy model private; update_cfg is this loop, unfiltered
        self.urdf, self.every = urdf, every
        self.model: yourdfpy.URDF = urdf._urdf
        self.collision = not urdf._load_meshes
        scene = self.model.collision_scene if self.collision else self.model.scene
        self.lever = float(np.linalg.norm(np.ptp(scene.bounds, axis=0))) if scene is not None else 1.0
        self.sent: list[np.ndarray | None] = [None] * len(urdf._joint_frames)
        self.frames_sent = 0  # over the GUI's life: the benchmark's count

    def __call__(self, cfg: np.ndarray) -> int:
        """Pose the robot at cfg (the URDF's actuated joints, rad or m); the number of frames sent."""
        return self.send(self.moves(cfg))

    def moves(self, cfg: np.ndarray) -> Moves:
        """The joint frames to send for cfg, and their poses: the kinematics, which send() does not repeat
        (so a caller computes them before it opens a batch, and holds every other thread's messages less)."""
        if self.every:
            return Moves(cfg, [])
        self.model.update_cfg(cfg)
        frames = []
        for i, joint in enumerate(self.urdf._joint_map_values):
            t = self.model.get_transform(joint.child, joint.parent, collision_geometry=self.collision)
            last = self.sent[i]
            if last is None or moved(last, t, self.lever) >= SHOWN_MOVE_M:
                frames.append((i, t))
        return Moves(cfg, frames)

    def send(self, m: Moves) -> int:
        """Send the frames of moves(); the number sent."""
        if self.every:
            self.urdf.update_cfg(m.cfg)
            self.frames_sent += len(self.sent)
            return len(self.sent)
        for i, t in m.frames:
            frame = self.urdf._joint_frames[i]
            frame.wxyz = viser.transforms.SO3.from_matrix(t[:3, :3]).wxyz
            frame.position = t[:3, 3]
            self.sent[i] = t
        self.frames_sent += len(m.frames)
        return len(m.frames)


def circle(center, radius: float, z: float, n: int = 64) -> np.ndarray:
    """(n, 2, 3) segments of a horizontal circle."""
    a = np.linspace(0, 2 * np.pi, n + 1)
    p = np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a), np.full(n + 1, z)])
    return np.stack([p[:-1], p[1:]], axis=1)


def polygon(vertices: np.ndarray, z: float) -> np.ndarray:
    p = np.column_stack([vertices, np.full(len(vertices), z)])
    return np.stack([p, np.roll(p, -1, axis=0)], axis=1)


def _px(width: float) -> dict:
    """A line `width` pixels wide. World-unit lines take a second, blended anti-aliasing
    pass in viser: in a browser without a GPU that cost 10-15% of the frame rate."""
    return dict(thickness=width, thickness_units="screen")


def _plot(gui, title: str, series: list[tuple[str, dict]]):
    """A uPlot against time in seconds, with one line per (label, style)."""
    x = np.zeros(1)
    return gui.add_uplot(
        data=(x, *[x] * len(series)),
        series=(viser.uplot.Series(label="t (s)"), *[viser.uplot.Series(label=lab, **kw) for lab, kw in series]),
        scales={"x": viser.uplot.Scale(time=False)},
        title=title,
        aspect=2.0,
    )


def _floor(xy) -> np.ndarray:
    return np.array([xy[0], xy[1], FLOOR_Z])


class _Lit:
    """A support's mark in the scene, orange while it carries force: an icosphere, or a rim's line segments."""

    def __init__(self, handle, off: tuple[int, int, int]):
        self.handle, self.off, self.on = handle, off, None

    def light(self, on: bool) -> None:
        if on == self.on:  # unchanged: nothing to send to the browsers
            return
        self.on = on
        color = ORANGE if on else self.off
        if isinstance(self.handle, viser.IcosphereHandle):
            self.handle.color = color
        else:
            self.handle.colors = np.broadcast_to(np.array(color, np.uint8), self.handle.points.shape).copy()


class Gui:
    def __init__(
        self,
        server: viser.ViserServer,
        scene: Scene,
        body: Body,
        candidates: Sequence[SupportCandidate],
        work_z: float,
        sup: Supervisor,
        actions: Actions,
        controls: bool = True,
        every_pose: bool = False,
    ):
        self.server, self.scene, self.sup, self.actions = server, scene, sup, actions
        self.candidates, self.arm_z = list(candidates), work_z
        self.trails = {"zmp": deque(maxlen=TRAIL), "fzmp": deque(maxlen=TRAIL)}
        self._refreshes = 0
        self._ranges: list[tuple[float, float]] = []  # the plots' y ranges as last sent
        self.preview_id = ""
        self._last_step_time = time.monotonic()
        self._trails_lock = threading.Lock()
        self.every_pose = every_pose  # send every link's pose at every state (the benchmark's before)
        self.top_views = 0  # top views sent: the benchmark's count
        self._lock = threading.Lock()
        server.gui.configure_theme(show_share_button=False, control_width="large", titlebar_content=None)
        cam = server.initial_camera
        cam.position, cam.look_at = camera(scene, work_z)
        cam.fov = CAMERA_FOV
        self._scene(body)
        self._panel()
        if not controls:  # replay: nothing to command, so nothing to press or drag
            hidden = (self.take, self.release, self.approve, self.replan, self.abort, self.estop, self.reset, self.control)
            for handle in (*hidden, self.gizmo):
                handle.visible = False
        self.controls = controls
        server.on_client_connect(self._connected)
        server.on_client_disconnect(self._disconnected)

    # -- the scene ---------------------------------------------------------------------
    def _scene(self, body: Body) -> None:
        s, sc = self.server.scene, self.scene
        # plain lights, no image-based lighting or shadows: a browser without a GPU (a
        # control-room thin client, CI) then still draws the live state at its rate
        s.configure_environment_map(None)
        s.configure_default_lights(enabled=True, cast_shadow=False)
        s.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, section_size=0.5, position=(0.0, 0.4, 0.0))
        urdf = body.load()
        self.pose = Pose(urdf, body)
        # the robot in one colour whose opacity the "Translucent robot" toggle sets, the ghost in one translucent blue
        rgba = (*ROBOT_RGB, SEE_THROUGH)
        if body.visual:
            live, ghost = dict(load_meshes=True, mesh_color_override=rgba), dict(load_meshes=True, mesh_color_override=GHOST_RGBA)
        else:
            kw = dict(load_meshes=False, load_collision_meshes=True)
            live = dict(kw, collision_mesh_color_override=rgba)
            ghost = dict(kw, collision_mesh_color_override=GHOST_RGBA)
        self.robot = ViserUrdf(self.server, urdf, root_node_name="/robot", **live)
        self.ghost = ViserUrdf(self.server, urdf, root_node_name="/ghost", **ghost)
        self.pose_robot, self.pose_ghost = Poser(self.robot, self.every_pose), Poser(self.ghost, self.every_pose)
        base = dict(position=body.base[:3, 3], wxyz=viser.transforms.SO3.from_matrix(body.base[:3, :3]).wxyz, show_axes=False)
        self.robot_root = s.add_frame("/robot", **base)
        self.ghost_root = s.add_frame("/ghost", **base, visible=False)
        # the wall, drawn as its outline and the ports' rims: round ports at their centres, the
        # planar arms' ports at their plane
        y = sc.wall_y
        (x0, x1), (z0, z1) = sc.wall_x, sc.wall_z
        wall = np.array([[x0, y, z0], [x1, y, z0], [x1, y, z1], [x0, y, z1]])
        s.add_line_segments("/glovebox/wall", np.stack([wall, np.roll(wall, -1, 0)], 1), WALL, **_px(3))
        rims = {}
        for name, port in sc.ports.items():
            a = np.linspace(0, 2 * np.pi, RIM_SEGMENTS + 1)
            z = port.center_z if port.round else self.arm_z
            ring = np.column_stack([port.center_x + port.radius * np.cos(a), np.full(len(a), y), z + port.radius * np.sin(a)])
            rims[name] = s.add_line_segments(f"/glovebox/{name}_port", np.stack([ring[:-1], ring[1:]], 1), RIM, **_px(2))
        # what lights up when a support carries force: the edge's point, or a round port's whole rim
        if all(p.round for p in sc.ports.values()):
            port_of = {a.name: a.port for a in sc.arms}
            self.candidate_marks = [_Lit(rims[port_of[c.arm]], RIM) for c in self.candidates]
        else:
            self.candidate_marks = [
                _Lit(s.add_icosphere(f"/glovebox/edges/{i}", radius=0.012, color=GREY, position=c.env_point), GREY)
                for i, c in enumerate(self.candidates)
            ]
        # floor overlays
        s.add_line_segments("/floor/support_polygon", polygon(sc.support_polygon, FLOOR_Z), OUTLINE, **_px(2))
        s.add_line_segments("/floor/safe_circle", circle(sc.zmp_desired, sc.safe_radius, FLOOR_Z), GREEN, **_px(2))
        self.zmp = s.add_icosphere("/floor/zmp", radius=0.018, color=GREEN, position=_floor(sc.zmp_desired))
        self.fzmp = s.add_icosphere("/floor/fzmp", radius=0.018, color=RED, position=_floor(sc.zmp_desired))
        self.zmp_trail = s.add_point_cloud("/floor/zmp_trail", np.zeros((1, 3)), GREEN, point_size=0.008, point_shape="circle")
        self.fzmp_trail = s.add_point_cloud("/floor/fzmp_trail", np.zeros((1, 3)), RED, point_size=0.008, point_shape="circle")
        self.ghost_zmp = s.add_icosphere("/floor/preview_zmp", radius=0.014, color=GREEN, opacity=0.4, visible=False)
        self.ghost_fzmp = s.add_icosphere("/floor/preview_fzmp", radius=0.014, color=RED, opacity=0.4, visible=False)
        # the approved plan's ZMP at the bridge's phase, while it executes: hollow and larger, so the
        # measured ZMP shows inside it, and apart from the preview's ghost, which keeps stepping
        self.planned_zmp = s.add_icosphere("/floor/planned_zmp", radius=0.03, color=GREEN, wireframe=True, visible=False)
        s.add_label("/floor/planned_zmp/label", "planned ZMP", position=(0.0, 0.0, 0.04))
        # the bar, live and previewed, and the force arrows
        self.bar = s.add_line_segments("/bar", np.zeros((1, 2, 3)), BAR, **_px(8))
        self.ghost_bar = s.add_line_segments("/ghost_bar", np.zeros((1, 2, 3)), GHOST_BAR, **_px(6), visible=False)
        # where the preview leaves the bar, and its gap to the target
        self.end_bar = s.add_line_segments("/preview_end", np.zeros((1, 2, 3)), GHOST_BAR, **_px(4), visible=False)
        self.gap_label = s.add_label("/preview_end/gap", "", position=(0.0, 0.0, 0.0), visible=False)
        # the reach map on the work plane: one translucent mesh per verdict
        self.reach_id = -1
        self.reach_meshes = {}
        self.arrows = s.add_arrows("/forces", np.zeros((1, 2, 3)), FORCE, shaft_radius=0.006, head_radius=0.014, head_length=0.03)
        self.labels = [s.add_label(f"/forces/label{i}", "", position=c.env_point) for i, c in enumerate(self.candidates)]
        # the target gizmo: dragged only in the horizontal plane at the arm height
        start = np.array([*sc.object_start, z])
        self.gizmo = s.add_transform_controls(
            "/goal", scale=GIZMO_SCALE, active_axes=(True, True, False), disable_rotations=True, disable_axes=True, position=start
        )
        self.goal_mark = s.add_icosphere("/goal/mark", radius=0.03, color=GREY)
        self.gizmo.on_update(self._released)

    # -- the panel -----------------------------------------------------------------------
    def _panel(self) -> None:
        g = self.server.gui
        self.status = g.add_markdown("**IDLE**")
        self.control = g.add_markdown("")
        self.take = g.add_button("Take control", icon=viser.Icon.HAND_STOP)
        self.take.on_click(lambda e: self._take(e))
        self.release = g.add_button("Release control", icon=viser.Icon.HAND_OFF, disabled=True)
        self.release.on_click(lambda e: self._release(e))
        self.approve = g.add_button("Approve", color="green", icon=viser.Icon.CHECK, disabled=True)
        self.approve.on_click(self._approve)
        self.approve_note = g.add_markdown("")
        self.replan = g.add_button("Replan", icon=viser.Icon.ROUTE, disabled=True)
        self.replan.on_click(self._replan)
        self.abort = g.add_button("Abort", color="orange", icon=viser.Icon.PLAYER_STOP)
        self.abort.on_click(lambda e: self._abort(e, "abort"))
        self.estop = g.add_button("E-STOP", color="red", icon=viser.Icon.ALERT_OCTAGON)
        self.estop.on_click(lambda e: self._abort(e, "E-STOP"))
        self.reset = g.add_button("Reset…", icon=viser.Icon.REFRESH, disabled=True)
        self.reset.on_click(self._reset)
        # the balance seen from above, the paper's Fig. 4, live: no body in the 3-D view can hide it
        first = self._balance()
        self._top_ranges = first.ranges()  # as last sent
        self.top_view = g.add_uplot(
            data=first.data(),
            series=(viser.uplot.Series(label="x (m)"), *[_top_series(*s) for s in SERIES]),
            scales=_top_scales(self._top_ranges),
            legend={"show": False},
            title=TOP_VIEW_TITLE,
            aspect=1.0,
        )
        with g.add_folder("View"):
            self.cameras = g.add_button_group("Camera", options=tuple(CAMERAS))
            self.cameras.on_click(self._camera)
            self.see_through = g.add_checkbox("Translucent robot", initial_value=True)
            self.see_through.on_update(lambda _: self._translucent())
        with g.add_folder("Preview"):
            self.play = g.add_checkbox("Play preview", initial_value=True)
            self.show_reach = g.add_checkbox("Reach map", initial_value=True)
            self.step = g.add_slider("Step", min=0, max=1, step=1, initial_value=0, disabled=True)
            self.preview_text = g.add_markdown("_no preview: drag the target and release it_")
        with g.add_folder("Live"):
            colors = ("blue", "red")
            self.plot_force = _plot(
                g, "support force per arm", [(f"‖f_S‖ {a} (N)", dict(stroke=c)) for a, c in zip(self.sup.arms, colors)]
            )
            self.plot_tau = _plot(
                g,
                "joint torque",
                [
                    ("‖τ‖ (N·m)", dict(stroke="black")),
                    ("limit: ‖τ‖ at which a joint saturates", dict(stroke="red", dash=(6, 4))),
                ],
            )
            self.plot_zmp = _plot(
                g,
                "ZMP distance from the centre",
                [("|ZMP − centre| (m)", dict(stroke="green")), ("r_s", dict(stroke="red", dash=(6, 4)))],
            )

    # -- callbacks (viser's thread pool): every click is checked here, not trusted -------
    def _camera(self, event) -> None:
        """One browser's camera to the preset clicked: a view is each supervisor's own."""
        eye, look = camera(self.scene, self.arm_z, event.target.value)
        with event.client.atomic():
            event.client.camera.position, event.client.camera.look_at = eye, look

    def _translucent(self) -> None:
        opacity = SEE_THROUGH if self.see_through.value else 1.0
        with self.server.atomic():
            for mesh in self.robot._meshes:  # ViserUrdf's; each a mesh of one colour
                mesh.opacity = opacity

    def _connected(self, client: viser.ClientHandle) -> None:
        cid = str(client.client_id)
        if self.controls:  # the browser's own line: who it is logged in as, and what that allows
            me = self.sup.person(cid)
            if me is None:
                you = "You are **not logged in**: you can press Abort and E-STOP, nothing else."
            elif me.role is Role.OBSERVER:
                you = f"You: `{me.name}`, **observer**: you see everything, and command only Abort and E-STOP."
            else:
                you = f"You: `{me.name}`, supervisor."
            client.gui.add_markdown(you, order=-1)
        self._record(self.sup.connected(cid))

    def _disconnected(self, client: viser.ClientHandle) -> None:
        self._record(self.sup.disconnected(str(client.client_id)))

    def _record(self, change: Control) -> None:
        if change.ok and change.text:
            self.actions.record(change.text)

    def _notify(self, client, title: str, body: str, color: str = "red") -> None:
        if client is not None:
            client.add_notification(title, body, auto_close_seconds=6.0, color=color)

    def _take(self, event) -> None:
        client = event.client
        cid = str(client.client_id)
        out = self.sup.take_control(cid)
        if out.ok:
            self._record(out)
            self._notify(client, "Control", "this browser holds control", color="green")
            return
        if out.holder is None:
            self._notify(client, "Control not taken", out.text)
            return
        # another supervisor holds it and has not released it: an override, confirmed, naming both
        me, holder, before = self.sup.person(cid), out.holder, self.sup.owner
        name = me.name if me is not None else cid
        with client.gui.add_modal(f"Take control from {holder.name}?") as modal:
            client.gui.add_markdown(
                f"`{holder.name}` holds control and has not released it. Taking it without their release is an "
                f"**override**, recorded for the session as: _override: {name} took control from {holder.name}_."
            )
            confirm = client.gui.add_button(f"Override: take control from {holder.name}", color="red")
            cancel = client.gui.add_button("Cancel")

            @confirm.on_click
            def _(e) -> None:
                modal.close()
                done = self.sup.override(str(e.client.client_id), holder)
                if not done.ok:
                    self._notify(e.client, "Control not taken", done.text)
                    return
                self._record(done)
                self._notify(e.client, "Control", f"taken from {holder.name} (override, recorded)", color="orange")
                previous = self.server.get_clients().get(int(before)) if before is not None else None
                self._notify(previous, "Control taken", f"{name} took control from you (override, recorded)", color="orange")

            cancel.on_click(lambda _: modal.close())

    def _release(self, event) -> None:
        out = self.sup.release_control(str(event.client.client_id))
        if out.ok:
            self._record(out)
        else:
            self._notify(event.client, "Control not released", out.text)

    def _released(self, event) -> None:
        client = event.client
        xy = np.asarray(self.gizmo.position[:2], float)
        if event.phase == "start":
            self.sup.begin_drag()
        if event.phase != "end":  # mid-drag: a drag goal, so the preview follows the mouse
            goal = self.sup.drag_goal(str(client.client_id), xy)
            if goal is not None:
                self.actions.send_goal(goal)
            return
        out = self.sup.release_goal(str(client.client_id), xy)
        if isinstance(out, str):
            self._notify(client, "Target not sent", out)
            # the gizmo is shared: put it back where the current goal is, for every browser
            back = self.sup.goal if self.sup.goal is not None else self.scene.object_start
            self.gizmo.position = (*back, self.arm_z)
            return
        self.actions.send_goal(out)

    def _approve(self, event) -> None:
        client = event.client
        ok, why = self.sup.approve_check(str(client.client_id))
        if not ok:
            self._notify(client, "Not approved", why)
            return
        preview, short = self.sup.preview, self.sup.confirm_text()
        if not short:
            self._send_approval(client, preview)
            return
        # a plan that ends short takes one deliberate step more: a confirmation that names the gap
        with client.gui.add_modal("Approve a plan that ends short?") as modal:
            client.gui.add_markdown(f"Plan `{preview.plan_id}` {short}.")
            confirm = client.gui.add_button(f"Approve, {100 * preview.final_error:.1f} cm short", color="orange")
            cancel = client.gui.add_button("Cancel")

            @confirm.on_click
            def _(e) -> None:
                modal.close()
                ok, why = self.sup.approve_check(str(e.client.client_id))
                if ok and self.sup.preview is preview:
                    self._send_approval(e.client, preview)
                else:
                    self._notify(e.client, "Not approved", why if not ok else "the preview changed: look at it again")

            cancel.on_click(lambda _: modal.close())

    def _send_approval(self, client, preview) -> None:
        accepted, reason = self.actions.approve(preview.plan_id, preview.digest, self.sup.who_of(str(client.client_id)))
        if accepted:
            self.sup.approved(preview.plan_id)
            self._notify(client, "Approved", f"plan {preview.plan_id} is executing", color="green")
        else:
            self._notify(client, "The bridge refused", reason)

    def _replan(self, event) -> None:
        client = event.client
        out = self.sup.replan(str(client.client_id))
        if isinstance(out, str):
            self._notify(client, "Not replanned", out)
            return
        self.actions.send_goal(out)

    def _abort(self, event, kind: str) -> None:
        # for every browser, observers included: stopping is never gated
        self.actions.abort(self.sup.who_of(str(event.client.client_id)), kind)

    def _reset(self, event) -> None:
        client = event.client
        ok, why = self.sup.reset_check(str(client.client_id))
        if not ok:
            self._notify(client, "Nothing reset", why)
            return
        with client.gui.add_modal("Reset the bridge?") as modal:
            client.gui.add_markdown(f"The bridge is **{self.sup.live.mode}**: {self.sup.live.fault or 'no fault text'}.")
            confirm = client.gui.add_button("Reset", color="red")
            cancel = client.gui.add_button("Cancel")

            @confirm.on_click
            def _(e) -> None:
                ok, why = self.sup.reset_check(str(e.client.client_id))
                if ok:
                    self.actions.reset(self.sup.who_of(str(e.client.client_id)))
                else:
                    self._notify(e.client, "Nothing reset", why)
                modal.close()

            cancel.on_click(lambda _: modal.close())

    # -- drawing (the service's refresh thread) ----------------------------------------
    def refresh(self) -> None:
        """Draw the supervisor's state: the panel first, in a batch of its own, then the scene.

        viser's client applies a batch that touches only the panel at once, and holds
        any batch with a scene change for its next frame: in a browser without a GPU
        a frame can take 100 ms, and the mode, the preview's verdict and the buttons
        should not wait for the ghost to be drawn.
        """
        with self._lock:
            for text in self.sup.changes():
                self.actions.record(text)
            with self.server.atomic():
                self._panel_state()
                self._preview_panel()
                self._refreshes += 1
                if self._refreshes % PLOT_EVERY == 0:  # a few hundred points a series: redrawn less often
                    self._plots()
            self.server.flush()
            time.sleep(BATCH_GAP_S)
            # the kinematics before the batch opens: while it is open, viser holds every thread's
            # messages (its batch is one counter for the server), the top view's among them
            live, ghost = self.sup.live, self._ghost_step()
            robot = None if live is None else self.pose_robot.moves(self.pose(live.q))
            ghost_moves = None if ghost is None else self.pose_ghost.moves(self.pose(ghost[0].q[ghost[1]]))
            with self.server.atomic():
                adopted = self.sup.take_adopted()
                if adopted is not None:  # the present's goal, which no drag here set
                    self.gizmo.position = (*adopted, self.arm_z)
                self.goal_mark.color = self.sup.goal_color()
                self._live(live, robot)
                self._preview_scene(ghost, ghost_moves)

    def top_view_loop(self, stop: threading.Event) -> None:
        """The top view at TOP_VIEW_PERIOD_S on a fixed schedule, in a thread of its own: its rate is
        then its own, not the refreshes' (a refresh that draws the scene waits for the scene's batch)."""
        due = time.monotonic()
        while not stop.wait(max(0.0, due - time.monotonic())):
            self.draw_top_view()
            due = max(due + TOP_VIEW_PERIOD_S, time.monotonic())  # after a stall: one at once, not the missed ones

    def _panel_state(self) -> None:
        """The heading is the bridge's mode, as its state says; what the supervisor is doing comes under it."""
        sup = self.sup
        view = sup.view()
        live = sup.live
        alive = " · ".join(f"{p} {'alive' if a else '**LOST**'}" for p, a in sup.alive.items())
        lines = [f"## {live.mode if live is not None else 'NO BRIDGE STATE'}", alive]
        if live is not None and live.riding:
            # the planner's stream is late: the motion goes on, but the supervisor should know it is the bridge's alone
            lines.append(
                f"**RIDING THROUGH** for {live.ridden_ms:.0f} ms: no command from the planner; the bridge follows "
                "the verified plan alone, and holds if the stream does not come back"
            )
        if sup.seq_warning is not None:
            lines.append(sup.seq_warning.text(time.monotonic()))
        if view in (View.PLANNING, View.PREVIEW):
            lines.append(f"**{view.value}**: {'planning the target' if view == View.PLANNING else 'a preview to review'}")
        outcome = sup.outcome()
        if outcome:
            lines.append(outcome)
        if live is not None:
            age_ms = (time.time_ns() - live.stamp_ns) / 1e6
            lines.append(f"bridge state {age_ms:.0f} ms old")
            fzmp = float(np.linalg.norm(live.fzmp - self.scene.zmp_desired))
            # the ZMP is measured (the soles' centre of pressure); no sensor sees the FZMP: it is the bridge's model
            lines.append(
                f"ZMP {live.zmp_distance:.3f} m, FZMP {fzmp:.3f} m from the centre (r_s {self.scene.safe_radius}; "
                "the FZMP by the model)"
            )
            planned = sup.planned_zmp()
            if planned is not None:
                far = float(np.linalg.norm(planned - self.scene.zmp_desired))
                lines.append(f"ZMP measured {live.zmp_distance:.3f} m, planned {far:.3f} m from the centre (hollow marker)")
            lines.append(f"base tilt {np.degrees(live.tilt):.1f}°")
            if live.fault:
                lines.append(f"**Last fault:** {live.fault}")
            if live.last_reject:
                lines.append(f"last rejected command ({live.rejected}): {live.last_reject}")
        if sup.last_status:
            lines.append(f"_{sup.last_status}_")
        self.status.content = "\n\n".join(lines)
        self.control.content = f"Control: {sup.holder_text()}"
        owner = sup.owner or ""
        self.release.disabled = sup.owner is None
        self.approve.disabled = not sup.approve_check(owner)[0]
        self.approve_note.content = f"**Ends short:** {sup.confirm_text()}" if sup.verdict() == Verdict.SHORT else ""
        self.replan.disabled = not sup.replan_check(owner)[0]
        self.reset.disabled = not sup.reset_check(owner)[0]

    def _live(self, live: Live | None, robot: Moves | None = None) -> None:
        """The robot at the state's q (robot: its moves, computed before the batch opened), the bar, the ZMP and
        FZMP and their trails, the candidates in contact and their forces."""
        if live is None:
            return
        self.pose_robot.send(robot if robot is not None else self.pose_robot.moves(self.pose(live.q)))
        self.bar.points = live.hands[None]
        for key, handle, trail, xy in (
            ("zmp", self.zmp, self.zmp_trail, live.zmp),
            ("fzmp", self.fzmp, self.fzmp_trail, live.fzmp),
        ):
            handle.position = _floor(xy)
            with self._trails_lock:  # the top view's thread reads them
                t = self.trails[key]
                t.append(_floor(xy))
                points = np.array(t)
            trail.points = points
        planned = self.sup.planned_zmp()
        self.planned_zmp.visible = planned is not None
        if planned is not None:
            self.planned_zmp.position = _floor(planned)
        active = live.gamma > SHOWN_FORCE
        for mark, on in zip(self.candidate_marks, active):
            mark.light(on)
        pts = [[p, p + ARROW_SCALE * f] for p, f, on in zip(live.contact_points, live.contact_forces, active) if on]
        self.arrows.visible = bool(pts)
        if pts:
            self.arrows.points = np.array(pts)
        for label, p, g, on in zip(self.labels, live.contact_points, live.gamma, active):
            label.visible = bool(on)
            if on:
                label.position, label.text = p + np.array([0.0, 0.0, 0.04]), f"{g:.1f} N"

    def _current_preview(self):
        """The preview of the current goal, if there is one to show: not once it has been executed."""
        p, done = self.sup.preview, self.sup.done
        if p is None or p.goal_id != self.sup.goal_id or (done is not None and done[0] == p.plan_id):
            return None
        return p

    def _preview_panel(self) -> None:
        p = self._current_preview()
        if p is None:
            self.step.disabled = True
            if self.sup.planning:
                self.preview_text.content = "_planning…_"
            elif self.sup.done is not None:
                self.preview_text.content = f"_done_: {self.sup.outcome()}"
            return
        if p.plan_id != self.preview_id:
            self.preview_id = p.plan_id
            self.step.max = len(p.q) - 1
            self.step.value = 0
            self.step.disabled = False
        if self.play.value and time.monotonic() - self._last_step_time > PREVIEW_PERIOD_S:
            self._last_step_time = time.monotonic()
            self.step.value = (int(self.step.value) + 1) % len(p.q)
        k = int(self.step.value)
        c = self.scene.zmp_desired
        if not p.feasible:
            head = "**NOT feasible**: " + self.sup.failure_text()
        elif p.reached:
            head = f"feasible, reaches the target ({1e3 * p.final_error:.1f} mm)"
        else:
            head = f"feasible, **{p.shortfall}**"
        forces = ", ".join(f"{c.name.split('/')[0]} {g:.1f} N" for c, g in zip(self.candidates, p.gamma[k]) if g > SHOWN_FORCE)
        self.preview_text.content = (
            f"Plan `{p.plan_id}`: {head}\n\nStep {k}/{len(p.q) - 1} ({p.phases[k]}, {p.status[k]}): "
            f"ZMP {np.linalg.norm(p.zmp[k] - c):.3f} m, FZMP {np.linalg.norm(p.fzmp[k] - c):.3f} m from the centre; "
            f"supports: {forces or 'none'}"
        )

    def _ghost_step(self) -> tuple[Preview, int] | None:
        """The preview drawn, and the step of it the ghost shows; None without one."""
        p = self.sup.drawn_preview()
        if p is None:
            return None
        # a preview not (yet) the current goal's is drawn where it ends: the step slider is the current one's
        return p, min(int(self.step.value), len(p.q) - 1) if p.goal_id == self.sup.goal_id else len(p.q) - 1

    def _preview_scene(self, ghost: tuple[Preview, int] | None, moves: Moves | None) -> None:
        shown = ghost is not None
        p, k = ghost if shown else (None, 0)
        self.ghost_root.visible = self.ghost_bar.visible = self.ghost_zmp.visible = self.ghost_fzmp.visible = shown
        self.end_bar.visible = self.gap_label.visible = shown and p.feasible
        self._reach_overlay()
        if not shown:
            return
        self.pose_ghost.send(moves)
        self.ghost_bar.points = p.hands[k][None]
        self.ghost_zmp.position, self.ghost_fzmp.position = _floor(p.zmp[k]), _floor(p.fzmp[k])
        if p.feasible:  # where the bar will end, and how far that is from the target
            self.end_bar.points = p.hands[-1][None]
            self.end_bar.colors = np.array(GREEN if p.reached else AMBER, np.uint8)[None, None].repeat(2, 1)
            self.gap_label.position = (*p.closest, self.arm_z + 0.05)
            self.gap_label.text = "reaches the target" if p.reached else f"{100 * p.final_error:.1f} cm short"

    def _reach_overlay(self) -> None:
        """The reach map on the work plane, drawn anew when a new one arrives: a square per cell."""
        m = self.sup.reach
        for mesh in self.reach_meshes.values():
            mesh.visible = bool(self.show_reach.value)
        if m is None or m.map_id == self.reach_id:
            return
        self.reach_id = m.map_id
        for mesh in self.reach_meshes.values():
            mesh.remove()
        half = 0.45 * (m.xs[1] - m.xs[0]) if len(m.xs) > 1 else 0.02
        for verdict, color in ((0, GREEN), (1, AMBER), (2, RED)):
            i, j = np.nonzero(m.verdict == verdict)
            if not len(i):
                continue
            c = np.column_stack([m.xs[i], m.ys[j], np.full(len(i), self.arm_z - REACH_BELOW)])
            corners = np.array([[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]])
            vertices = (c[:, None, :] + corners[None]).reshape(-1, 3)
            base = 4 * np.arange(len(i))[:, None]
            faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
            self.reach_meshes[verdict] = self.server.scene.add_mesh_simple(
                f"/reach/{verdict}", vertices, faces, color=color, opacity=REACH_OPACITY, side="double",
                cast_shadow=False, receive_shadow=False, visible=bool(self.show_reach.value),
            )  # fmt: skip

    def _plots(self) -> None:
        d = self.sup.plot_data()
        if d.shape[1] < 2:
            return
        t, arms = d[0], len(self.sup.arms)
        self.plot_force.data = (t, *d[1 : 1 + arms])
        self.plot_tau.data = (t, d[1 + arms], d[2 + arms])
        self.plot_zmp.data = (t, d[3 + arms], np.full_like(t, self.scene.safe_radius))
        ranges = self.sup.plot_ranges(d)
        if ranges != self._ranges:  # a scales dict is sent again whenever it is assigned
            self._ranges = ranges
            for plot, (lo, hi) in zip((self.plot_force, self.plot_tau, self.plot_zmp), ranges):
                plot.scales = {"x": viser.uplot.Scale(time=False), "y": viser.uplot.Scale(range=(lo, hi))}

    def _balance(self) -> Balance:
        """What the top view shows now: the scene file's polygon and circle, the states' ZMP and FZMP and
        their trails, the preview's planned ZMP, and the approved plan's at the bridge's phase while it executes."""
        live, p, planned = self.sup.live, self.sup.drawn_preview(), self.sup.planned_zmp()
        none = np.zeros((0, 2))
        with self._trails_lock:
            trails = {k: np.array([t[:2] for t in v]).reshape(-1, 2) for k, v in self.trails.items()}
        return Balance(
            polygon=self.scene.support_polygon,
            center=self.scene.zmp_desired,
            radius=self.scene.safe_radius,
            zmp_trail=trails["zmp"],
            fzmp_trail=trails["fzmp"],
            zmp=none if live is None else live.zmp[None],
            fzmp=none if live is None else live.fzmp[None],
            preview=none if p is None else p.zmp,
            planned=none if planned is None else planned[None],
        )

    def draw_top_view(self) -> None:
        """Send the top view of _balance(): top_view_loop's tick, and a replay's at each seek."""
        b = self._balance()
        ranges = b.ranges()
        if ranges != self._top_ranges:  # a scales dict is sent again whenever it is assigned
            self._top_ranges = ranges
            self.top_view.scales = _top_scales(ranges)
        self.top_view.data = b.data()
        self.top_views += 1


def _top_scales(ranges) -> dict:
    (x0, x1), (y0, y1) = ranges
    return {"x": viser.uplot.Scale(time=False, auto=False, range=(x0, x1)), "y": viser.uplot.Scale(auto=False, range=(y0, y1))}


def _top_series(label: str, kind: str, color: str) -> viser.uplot.Series:
    """A top-view series in uPlot's terms: a line, or dots with no line between them (a transparent stroke)."""
    rgb = {"outline": OUTLINE, "zmp": GREEN, "fzmp": RED, "preview": GHOST_BAR}[color]
    css = "rgb({},{},{})".format(*rgb)
    if kind == "line":
        return viser.uplot.Series(label=label, stroke=css, width=2, points={"show": False})
    size, fill = {"trail": (4, css), "dot": (10, css), "ring": (16, "rgba(0,0,0,0)")}[kind]
    dots = {"show": True, "size": size, "space": 0, "fill": fill, "stroke": css, "width": 2}
    return viser.uplot.Series(label=label, stroke="rgba(0,0,0,0)", points=dots)
