"""The MuJoCo backend (bridge.engine): the world it builds from the files, and what physics says of a plan.

The engine shares no code with the planner's statics: where the two agree, the statics are
confirmed by an independent model; where they do not, the difference is measured here.
Streams run in lock-step (each command advances the engine to its stream time), so no
outcome depends on this machine's speed.
"""

import time

import mujoco
import numpy as np
import pytest

from assets import cache_dir
from bridge.config import BridgeConfig
from bridge.engine.config import EngineConfig
from bridge.engine.robot import EngineRobot
from bridge.engine.world import build
from bridge.errors import BridgeError
from bridge.service import UNSAFE_TEST, Bridge
from planner.physics import Controller
from planner.planning import interpolate, segment_times, stream_length, stream_phase

pytestmark = pytest.mark.slow  # seconds of engine time each
RATE_HZ, SEGMENT_S = 500.0, 0.5  # the planner service's defaults


def _engine(world, **cfg) -> EngineRobot:
    return EngineRobot(world.robot, world.scene, world.candidates, world.q_start, EngineConfig(lockstep=True, **cfg))


def _stand(world, r: EngineRobot, seconds: float = 0.5) -> None:
    """Hold the start with the equilibrium torque for `seconds` of engine time, in lock-step."""
    tau = Controller(world.robot, world.scene, list(world.candidates))(world.q_start, np.zeros(len(world.candidates)))
    r.command(world.q_start, tau, t=0.0)
    r.command(world.q_start, tau, t=seconds)


def _stream(world, r: EngineRobot, plan, after: float = 0.5, probe=None):
    """The planner service's stream of `plan` (the equilibrium at every tick), in lock-step from `after`
    s of stream time (the stand's end); each waypoint's first measurement at or past its phase, and all.
    probe(phase), if given, is called at every tick once the engine has stepped to it."""
    ctrl = Controller(world.robot, world.scene, list(world.candidates))
    qs = np.array([plan.start, *(w.q for w in plan.waypoints)])
    gammas = np.array([np.zeros(len(world.candidates)), *(w.gamma for w in plan.waypoints)])
    durations = segment_times(qs, SEGMENT_S)
    at, every = {}, []
    for seq in range(stream_length(RATE_HZ, durations) + 1):
        phase = stream_phase(seq, RATE_HZ, durations)
        q, gamma = interpolate(qs, phase), interpolate(gammas, phase)
        r.command(q, ctrl(q, gamma), t=after + seq / RATE_HZ)
        m = r.measure()
        every.append(m)
        if probe is not None:
            probe(phase)
        k = int(np.floor(phase + 1e-9))
        if k >= 1 and k - 1 not in at:
            at[k - 1] = m
    return at, every


def _rim_gap(r: EngineRobot):
    """gap() → m: the least of the engine's own distances between each forearm's collision mesh and the
    capsules of its port's ring (mj_geomDistance; < 0 overlapping), as the engine stands then."""
    m = r.m
    pairs = []
    for link, port in (("leftForearmLink", "left"), ("rightForearmLink", "right")):
        body = m.body(link).id
        mesh = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_contype[g]]
        ring = [g for g in range(m.ngeom) if (m.geom(g).name or "").startswith(f"{port}.rim#")]
        pairs += [(a, b) for a in mesh for b in ring]

    def gap() -> float:
        with r.lock:
            return min(mujoco.mj_geomDistance(m, r.d, a, b, 0.05, None) for a, b in pairs)

    return gap


@pytest.fixture(scope="module")
def paper_path(paper_planner):
    plan = paper_planner.plan()
    assert plan.feasible
    return plan


def test_the_engine_world_is_built_from_the_files(world):
    scene = world.scene
    em = build(world.robot, scene, world.q_start, world.candidates, 15.6)
    m = em.model
    assert m.opt.timestep == 0.001
    assert m.nu == world.robot.nq  # one motor per free joint, at the URDF's effort
    np.testing.assert_allclose(em.effort, world.robot.effort_limit)
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 1], world.robot.effort_limit)
    assert m.jnt_type[m.body_jntadr[em.base]] == mujoco.mjtJoint.mjJNT_FREE  # the robot stands, free
    # the bar: the mass asked for, a solid cylinder's inertia of the scene's length and radius
    L, r = scene.object_length, scene.object_radius
    assert m.body_mass[em.bar] == pytest.approx(15.6)
    np.testing.assert_allclose(m.body_inertia[em.bar], [15.6 * r**2 / 2, *[15.6 * (3 * r**2 + L**2) / 12] * 2], rtol=1e-9)
    # each support candidate has its own post, and its forearm's body
    assert all(len(geoms) == 1 and len(bodies) >= 1 for bodies, geoms in em.supports)
    bare = build(world.robot, scene, world.q_start, world.candidates, 15.6, supports=False)
    assert all(not geoms for _, geoms in bare.supports) and bare.model.ngeom < m.ngeom


def test_a_bad_bar_mass_is_refused_by_name(world):
    with pytest.raises(BridgeError, match="bar mass must be a finite number > 0 kg"):
        build(world.robot, world.scene, world.q_start, world.candidates, float("nan"))


def test_valkyries_urdf_is_made_readable_in_the_cache(valkyrie_world):
    w = valkyrie_world
    em = build(w.robot, w.scene, w.q_start, w.candidates, w.scene.object_mass)
    src = em.readable
    assert src.urdf.is_relative_to(cache_dir())  # never the repository, never the installed package
    text = src.urdf.read_text()
    assert ".dae" not in text and text.count(".stl") >= 50
    # the virtual links: sensors' frames of 1e-7 kg, which MuJoCo refuses as bodies
    assert len(src.dropped) == 5 and "leftTorsoImu_Frame" in src.dropped
    assert em.model.body_subtreemass[0] == pytest.approx(w.robot.mass + w.scene.object_mass, rel=1e-6)
    assert em.model.nu == 14


def test_in_lock_step_a_stream_starts_from_the_same_state_however_long_the_approval_took(world, paper_path):
    """The bridge holds at start-up, then the stream's first command comes when the supervisor approves:
    in lock-step the first hold settles settle_s of engine time and nothing runs until the stream, so the
    same stream gives the same physics, bit for bit, after a wait of 0 or 0.3 s of wall time."""
    hold = Controller(world.robot, world.scene, list(world.candidates))(world.q_start, np.zeros(len(world.candidates)))
    runs = []
    for wait_s in (0.0, 0.3):
        r = _engine(world)
        try:
            r.hold(hold)
            settled = r.steps
            time.sleep(wait_s)
            assert r.steps == settled == round(r.cfg.settle_s / r.m.opt.timestep)
            _, every = _stream(world, r, paper_path, after=0.0)
            runs.append(every)
        finally:
            r.close()
    a, b = runs
    assert len(a) == len(b) > 1000
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.q, y.q)
        np.testing.assert_array_equal(x.gamma, y.gamma)
        np.testing.assert_array_equal(x.zmp, y.zmp)


def test_standing_still_the_soles_measure_the_plans_zmp(world, paper_path):
    """Physics against the statics (Eqs. 1-2): with nothing to lean on, the centre of pressure the soles
    measure is the planner's FZMP at waypoint 0, to within 1 mm."""
    r = _engine(world, supports=False)
    try:
        _stand(world, r)
        m = r.measure()
    finally:
        r.close()
    planned = paper_path.waypoints[0].evaluation.fzmp
    assert np.linalg.norm(m.zmp - planned) < 1e-3, (m.zmp, planned)
    assert np.linalg.norm(m.fzmp - planned) < 1e-3  # the engine's own FZMP (its centre of mass) agrees too
    assert m.tilt < np.radians(0.1)


def test_leaning_is_what_keeps_the_robot_up(world, paper_path):
    """The paper's claim, in physics: its path, streamed with nothing to lean on, tips the robot over
    its soles' front edge; with the port edges, the same stream leaves it upright, leaning on them."""
    bare = _engine(world, supports=False)
    try:
        _stand(world, bare)
        _, every = _stream(world, bare, paper_path)
    finally:
        bare.close()
    tilt = np.degrees(max(m.tilt for m in every))
    print(f"without supports: max tilt {tilt:.1f}°")
    assert tilt > 5.0

    r = _engine(world)
    try:
        _stand(world, r)
        at, every = _stream(world, r, paper_path)
    finally:
        r.close()
    tilt = np.degrees(max(m.tilt for m in every))
    centre = world.scene.zmp_desired
    for k, m in sorted(at.items()):
        w = paper_path.waypoints[k]
        print(
            f"wp {k}: ZMP {np.linalg.norm(m.zmp - centre):.4f} m (planned {np.linalg.norm(w.evaluation.zmp - centre):.4f}), "
            f"γ {np.round(m.gamma, 1)} N (planned {np.round(w.gamma, 1)}), bar {m.object.round(4)}"
        )
    print(f"with supports: max tilt {tilt:.2f}°")
    assert tilt < 2.0
    # the paper's point: at waypoint 8 the FZMP (the engine's, from its own centre of mass) is past the
    # soles' front edge, 0.16 m, where no robot standing on its soles alone could hold it
    assert np.linalg.norm(at[8].fzmp - centre) > 0.16 + 0.04
    assert max(at[8].gamma) > 20.0  # it stays up by leaning: the forearms carry the load at the far end
    # the soles' centre of pressure stays on the soles: the supports hold it inside the polygon
    assert max(np.max(np.abs(m.zmp - centre) - [0.23, 0.16]) for m in every) < 1e-3


def test_the_zmp_fault_cannot_be_switched_off_outside_a_test(monkeypatch):
    monkeypatch.delenv(UNSAFE_TEST, raising=False)
    with pytest.raises(BridgeError, match=f"only in a test \\({UNSAFE_TEST}=1\\)"):
        Bridge(BridgeConfig(zmp_fault=False))


def test_valkyries_path_in_physics_holds_its_zmp_until_its_forearm_mesh_misses_the_rim(valkyrie_world, valkyrie):
    """Valkyrie's scene path in the engine: where no support is planned the soles measure the planned ZMP to
    within 1 mm; at the first planned lean the forearm's mesh (its convex hull) does not reach the rim its
    planner's capsule touches (ρ is the mesh's farthest vertex from the axis), and no force is measured.
    The engine's own distance says why: over a millimetre between mesh and ring through the segment where
    the plan's lean ramps up, at whose end the planner's capsule touches the rim (README.md, In physics)."""
    w = valkyrie_world
    plan = valkyrie.plan()
    assert plan.feasible
    r = _engine(w)
    try:
        _stand(w, r)
        gap, gaps = _rim_gap(r), []
        at, _ = _stream(w, r, plan, probe=lambda phase: gaps.append((phase, gap())))
    finally:
        r.close()
    centre = w.scene.zmp_desired
    free = [k for k, wp in enumerate(plan.waypoints) if not np.any(wp.gamma > 1.0) and k in at]
    lean = next(k for k, wp in enumerate(plan.waypoints) if np.any(wp.gamma > 1.0))
    # γ ramps up from waypoint lean - 1 (phase lean) to waypoint lean (phase lean + 1), where φ = 0
    assert all(abs(c.phi) < 1e-6 for c in plan.waypoints[lean].evaluation.contacts)
    before = [g for phase, g in gaps if phase <= lean + 1]
    print(f"engine's forearm-to-ring distance up to waypoint {lean}: {min(before) * 1e3:.2f}-{max(before) * 1e3:.2f} mm")
    assert min(before) > 1e-3, min(before)
    for k in sorted(at):
        print(
            f"wp {k}: ZMP {np.linalg.norm(at[k].zmp - centre):.4f} m "
            f"(planned {np.linalg.norm(plan.waypoints[k].evaluation.zmp - centre):.4f}), "
            f"γ {np.round(at[k].gamma, 1)} N (planned {np.round(plan.waypoints[k].gamma, 1)})"
        )
    assert len(free) >= 6
    for k in free:
        assert np.linalg.norm(at[k].zmp - plan.waypoints[k].evaluation.zmp) < 1e-3, k
    assert np.all(at[lean].gamma < 1.0), at[lean].gamma  # the model error the product must live with


def test_the_simulated_faults_and_noise_work_on_the_engine_too(world):
    """--fail-after: the interface stops answering at command N, for good; --q-noise and --force-noise are on what
    is reported, never on the physics."""
    r = EngineRobot(world.robot, world.scene, world.candidates, world.q_start, EngineConfig(lockstep=True), fail_after=2)
    try:
        r.command(world.q_start, np.zeros(world.robot.nq), t=0.0)
        with pytest.raises(ConnectionError, match="stopped answering after 2 commands"):
            r.command(world.q_start, np.zeros(world.robot.nq), t=0.01)  # the second, as on the quasi-static robot
        with pytest.raises(ConnectionError):
            r.measure()  # and for good
    finally:
        r.close()
    r = EngineRobot(
        world.robot,
        world.scene,
        world.candidates,
        world.q_start,
        EngineConfig(lockstep=True),
        q_noise=1e-3,
        force_noise=0.5,
        seed=1,
    )
    try:
        _stand(world, r)
        true = r.latest
        a, b = r.measure(), r.measure()
    finally:
        r.close()
    assert 0 < np.abs(a.q - true.q).max() < 6e-3 and not np.array_equal(a.q, b.q)
    assert np.all((a.gamma > 0) == (true.gamma > 0)) and not np.array_equal(a.gamma, true.gamma)
    np.testing.assert_array_equal(a.zmp, true.zmp)  # the soles' measurement is the physics'
