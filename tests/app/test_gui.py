"""The GUI's callbacks on a real viser server: every click is re-checked on the server."""

import socket
import threading
import time
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
import viser

from app.gui import FLOOR_Z, Body, Gui
from app.login import serve
from app.supervisor import Supervisor
from app.users import Role, User
from glovebox.harness import wait_for
from tests.app.messages import plan as _plan
from tests.app.messages import state as _state
from wire.errors import SessionError


class Recorder:
    def __init__(self, approve=(True, "accepted")):
        self.goals, self.approvals, self.aborts, self.resets, self.records = [], [], [], [], []
        self.answer = approve

    def send_goal(self, goal):
        self.goals.append(goal)

    def approve(self, plan_id, digest, who):
        self.approvals.append((plan_id, who))
        return self.answer

    def abort(self, who, reason):
        self.aborts.append((who, reason))

    def reset(self, who):
        self.resets.append(who)

    def record(self, text):
        self.records.append(text)


class Client:
    def __init__(self, cid):
        self.client_id, self.notes = cid, []

    def add_notification(self, title, body, **kw):
        self.notes.append((title, body))


@pytest.fixture
def gui(planner):
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    robot, scene = planner.robot, planner.scene
    people = {"1": User("alice", Role.SUPERVISOR), "2": User("olive", Role.OBSERVER)}.get
    sup = Supervisor(robot.joint_names, [c.arm for c in planner.candidates], robot.effort_limit, plot_period=0.0, people=people)
    sup.on_alive("bridge", True)
    actions = Recorder()
    g = Gui(server, scene, Body.of(robot), planner.candidates, planner.world.work_height, sup, actions)
    yield g, sup, actions
    server.stop()


def _event(cid, phase="end"):
    return SimpleNamespace(client=Client(cid), phase=phase)


def test_an_observers_clicks_do_nothing_but_say_why(gui):
    g, sup, actions = gui
    sup.connected("1")
    goal = sup.release_goal("1", [0.0, 0.9])
    sup.on_plan(_plan(goal.goal_id))
    sup.on_state(_state())
    e = _event("2")
    g._approve(e)
    g._released(e)
    g._take(e)
    g._release(e)
    assert actions.approvals == [] and actions.goals == [] and actions.records == []
    assert [t for t, _ in e.client.notes] == ["Not approved", "Target not sent", "Control not taken", "Control not released"]
    assert all("olive is an observer" in why for _, why in e.client.notes[:3]), e.client.notes
    assert sup.owner == "1"


def test_the_holder_approves_the_current_preview(gui):
    g, sup, actions = gui
    sup.connected("1")
    g.gizmo.position = (0.05, 0.9, g.arm_z)
    g._released(_event("1", phase="start"))
    g._released(_event("1", phase="update"))  # the mouse held still: no second drag goal
    (dragged,) = actions.goals
    assert dragged.drag and dragged.goal_id == 1
    sup.on_plan(_plan(dragged.goal_id))
    sup.on_state(_state())
    g.refresh()
    assert g.approve.disabled  # a drag goal's preview is drawn, never approved: the mouse is still down
    assert g.ghost_root.visible
    g._released(_event("1"))
    goal = actions.goals[-1]
    assert goal.goal_id == 2 and not goal.drag and goal.target == dragged.target
    g.refresh()
    assert g.approve.disabled and g.ghost_root.visible  # the drag's ghost stays until the release's preview
    sup.on_plan(_plan(dragged.goal_id))  # a late copy of the drag's: not the current goal's
    g.refresh()
    assert g.approve.disabled
    g._released(_event("1", phase="update"))  # an update viser delivers after the release: nothing sent
    assert actions.goals[-1] is goal
    sup.on_plan(_plan(goal.goal_id))
    g.refresh()
    assert not g.approve.disabled
    e = _event("1")
    g._approve(e)
    assert actions.approvals == [("p2", "alice")] and e.client.notes[0][0] == "Approved"  # the released goal's
    assert goal.who == "alice"


def test_a_bridge_refusal_reaches_the_browser(gui):
    g, sup, actions = gui
    actions.answer = (False, "plan p1 is stale: the latest plan seen is p2")
    sup.connected("1")
    goal = sup.release_goal("1", [0.0, 0.9])
    sup.on_plan(_plan(goal.goal_id))
    sup.on_state(_state())
    e = _event("1")
    g._approve(e)
    assert e.client.notes == [("The bridge refused", "plan p1 is stale: the latest plan seen is p2")]


def test_an_infeasible_preview_disables_approve_and_names_the_constraint(gui):
    g, sup, actions = gui
    sup.connected("1")
    goal = sup.release_goal("1", [0.0, 1.8])
    sup.on_plan(_plan(goal.goal_id, feasible=False, reason="waypoint 1: ..."))
    sup.on_state(_state())
    g.refresh()
    assert g.approve.disabled
    assert g.goal_mark.color == (220, 40, 40)
    assert "NOT feasible" in g.preview_text.content and "outside the safe circle" in g.preview_text.content
    g._approve(_event("1"))
    assert actions.approvals == []


def test_abort_is_for_everyone(gui):
    g, sup, actions = gui
    sup.connected("1")
    g._abort(_event("2"), "E-STOP")
    g._abort(_event("9"), "abort")  # a browser whose login ended still stops the robot
    assert actions.aborts == [("olive", "E-STOP"), ("app:9", "abort")]


def test_release_and_take_control_are_recorded(gui):
    g, sup, actions = gui
    sup.connected("1")
    g._release(_event("1"))
    assert sup.owner is None and actions.records == ["control: alice released control"]
    e = _event("1")
    g._take(e)
    assert sup.owner == "1" and actions.records[-1] == "control: alice took control (browser 1)"
    assert e.client.notes == [("Control", "this browser holds control")]


def test_a_repeated_state_is_not_drawn_and_the_panel_says_so(gui):
    g, sup, actions = gui
    sup.on_state(_state("HOLD", seq=7))
    sup.on_state(_state("FAULT", seq=7))
    g.refresh()
    assert "## HOLD" in g.status.content
    assert "1 bridge state(s) not shown" in g.status.content and "seq 7 repeats seq 7" in g.status.content


def test_live_state_draws_forces_and_trails(gui):
    g, sup, actions = gui
    gamma = np.array([0.0, 12.0, 12.0, 0.0])
    for _ in range(3):
        sup.on_state(_state(gamma=gamma))
        g.refresh()
    assert g.arrows.visible and g.labels[1].visible and g.labels[1].text == "12.0 N"
    assert not g.labels[0].visible
    assert g.candidate_marks[1].handle.color == (255, 140, 0) and g.candidate_marks[0].handle.color != (255, 140, 0)
    assert "FZMP" in g.status.content


def test_while_executing_the_planned_zmp_at_the_phase_is_drawn_beside_the_measured(gui):
    g, sup, actions = gui
    sup.connected("1")
    goal = sup.release_goal("1", [0.0, 0.9])
    sup.on_plan(_plan(goal.goal_id, zmp=[[0.0, 0.0], [0.0, 0.04], [0.02, 0.06]]))
    g._approve(_event("1"))
    sup.on_state(_state("EXECUTING", plan_id="p1", phase=2.5, tilt=np.radians(1.5)))
    g.refresh()
    planned = np.array([0.01, 0.05])  # phase k is waypoint k − 1: halfway from waypoint 1 to 2
    assert g.planned_zmp.visible
    np.testing.assert_allclose(g.planned_zmp.position, [*planned, FLOOR_Z])
    far = np.linalg.norm(planned - g.scene.zmp_desired)
    assert f"ZMP measured 0.100 m, planned {far:.3f} m from the centre" in g.status.content, g.status.content
    assert "base tilt 1.5°" in g.status.content
    # before waypoint 0 the plan carries no ZMP of its own start: waypoint 0's; past the end, the last's
    np.testing.assert_allclose([sup.preview.zmp_at(0.5), sup.preview.zmp_at(3.0)], [[0.0, 0.0], [0.02, 0.06]])
    sup.on_state(_state("EXECUTING", plan_id="p9", phase=1.0))  # not the plan this GUI previewed: nothing to compare
    g.refresh()
    assert not g.planned_zmp.visible and "ZMP measured" not in g.status.content
    sup.on_state(_state("IDLE"))
    g.refresh()
    assert not g.planned_zmp.visible and "ZMP measured" not in g.status.content
    assert "base tilt 0.0°" in g.status.content


def test_a_ride_through_is_said_while_it_lasts(gui):
    g, sup, _ = gui
    sup.on_state(_state("EXECUTING", plan_id="p1", phase=2.5, riding=True, ridden_ms=37.4))
    g.refresh()
    assert "## EXECUTING" in g.status.content and "**RIDING THROUGH** for 37 ms" in g.status.content
    sup.on_state(_state("EXECUTING", plan_id="p1", phase=2.6, ridden_ms=52.0))  # the stream is back
    g.refresh()
    assert "RIDING THROUGH" not in g.status.content


def test_a_busy_gui_port_is_an_error_not_a_move():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(SessionError, match=f"cannot listen on tcp/127.0.0.1:{port}"):
            serve("127.0.0.1", port, None)


@pytest.fixture(scope="module")
def valkyrie(valkyrie_world):
    return valkyrie_world


def test_valkyrie_is_drawn_in_its_own_meshes_where_pinocchio_has_it(valkyrie):
    w = valkyrie
    robot, body = w.robot, Body.of(w.robot)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        sup = Supervisor(robot.joint_names, [c.arm for c in w.candidates], robot.effort_limit, plot_period=0.0)
        g = Gui(server, w.scene, body, w.candidates, w.work_height, sup, Recorder())
        urdf = g.robot._urdf
        meshes = [v.geometry.mesh.filename for link in urdf.robot.links for v in link.visuals if v.geometry.mesh]
        assert body.visual and len(meshes) > 40 and all(body.mesh_file(m).endswith(".dae") for m in meshes)
        np.testing.assert_allclose(g.robot_root.position, robot.base[:3, 3])
        lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
        q = np.random.default_rng(3).uniform(lo, hi)
        sup.on_state(_state(q=q, k=2, gamma=np.array([30.0, 0.0])))
        g.refresh()
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        # the links that move and some the reduction locked, drawn where the reduced model has them
        for link in ("leftForearmLink", "rightPalm", "leftFoot", "torso", "head"):
            drawn = body.base @ urdf.get_transform(link)
            np.testing.assert_allclose(drawn, data.oMf[robot.model.getFrameId(link)].homogeneous, atol=1e-9, err_msg=link)
        # each arm's support lights its own port's rim, as a whole
        assert [m.on for m in g.candidate_marks] == [True, False]
        assert g.candidate_marks[0].handle.points.shape == (64, 2, 3)
        rim = g.candidate_marks[0].handle.points.reshape(-1, 3)
        center = w.scene.port_center("left")
        np.testing.assert_allclose(np.linalg.norm(rim - center, axis=1), w.scene.ports["left"].radius, atol=1e-6)
    finally:
        server.stop()


def test_a_link_pose_goes_out_only_when_it_moved_visibly(gui):
    """Under SHOWN_MOVE_M nothing is sent again; a visible move sends the links it moved, and the drawn
    robot ends where the model has it, within a chain's tolerances."""
    from app.gui import SHOWN_MOVE_M

    g, sup, _ = gui
    q = np.zeros(g.pose.index.size)
    first = g.pose_robot(g.pose(q))
    assert first == len(g.pose_robot.sent)  # the first pose: every frame
    tiny = SHOWN_MOVE_M / g.pose_robot.lever / 10  # rad: a tenth of the tolerance at the robot's extent
    assert g.pose_robot(g.pose(q + tiny)) == 0
    sent = g.pose_robot(g.pose(q + 0.2))
    assert 0 < sent <= len(g.pose_robot.sent)
    model = g.pose_robot.model
    for joint, frame in zip(g.robot._joint_map_values, g.robot._joint_frames):
        t = model.get_transform(joint.child, joint.parent, collision_geometry=g.pose_robot.collision)
        np.testing.assert_allclose(frame.position, t[:3, 3], atol=SHOWN_MOVE_M)
    # the benchmark's before: every frame, every time
    g.pose_robot.every = True
    assert g.pose_robot(g.pose(q + 0.2)) == len(g.pose_robot.sent)


def test_the_top_view_draws_the_states_zmp_and_the_scene_circle(gui):
    from app.topview import SERIES

    g, sup, _ = gui
    sup.on_state(_state())
    g.refresh()  # the live state drawn: its trails
    g.draw_top_view()
    data = g.top_view.data
    labels = [label for label, _, _ in SERIES]
    x, zmp = data[0], data[1 + labels.index("ZMP")]
    np.testing.assert_allclose([x[np.isfinite(zmp)][0], zmp[np.isfinite(zmp)][0]], sup.live.zmp)
    circle = data[1 + labels.index("safe circle r_s")]
    ok = np.isfinite(circle)
    np.testing.assert_allclose(np.hypot(x[ok] - g.scene.zmp_desired[0], circle[ok] - g.scene.zmp_desired[1]), g.scene.safe_radius)
    assert g.top_views >= 1


def test_the_top_view_has_a_thread_of_its_own_that_stops_when_told(gui):
    g, sup, _ = gui
    sup.on_state(_state())
    stop = threading.Event()
    thread = threading.Thread(target=g.top_view_loop, args=(stop,), daemon=True)
    thread.start()
    try:
        # no refresh runs: the top views are the loop's alone
        wait_for(lambda: g.top_views >= 3, 10, "three top views from the loop")
    finally:
        stop.set()
        thread.join(5)
    assert not thread.is_alive()
    sent = g.top_views
    time.sleep(0.3)  # three periods: a loop still running would have sent again
    assert g.top_views == sent
