"""The MuJoCo backend (bridge.backend): the streamed torques against contact dynamics.

The engine steps at 1 ms in its own thread (mj_step releases the GIL, so the bridge's
callbacks run beside it), each step applying the joint servo (bridge.engine.servo) to the
latest command. Two clocks:
- real time (the product's): the thread keeps the engine at the wall clock;
- lock-step (for tests): while a plan streams, the engine advances only with it, to each
  command's stream time, so what the stream does is the same on any machine. The first
  hold settles the contacts for a fixed engine time (EngineConfig.settle_s) and the engine
  then waits for the first command, so the first stream starts from the same state however
  long its approval took. While the bridge holds after a stream (a fault, an abort or its
  last command) it runs in real time: what a hold does to the robot is for physics to say.

Everything it reports is what the engine computes (never the planner's statics):
- q and the applied τ of the free joints;
- the support forces: the contact forces between each support link and its rim or
  edges, summed per candidate (γ their magnitude, friction included);
- the bar's centre and the hands' grasp points;
- the measured ZMP: the centre of pressure of the floor's contact forces on the soles,
  as a real robot's foot force sensors give it;
- the base's tilt: the angle between the base's z axis now and at the start.
The FZMP is the model's, as no sensor can measure it: the centre of pressure the floor
would have if the supports carried nothing, from the engine's centre of mass of the robot
and the bar and the forces applied to the bar, quasi-statically.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time

import mujoco
import numpy as np

from bridge.backend import FailAfter, Measurement
from bridge.engine.config import EngineConfig
from bridge.engine.servo import Gains, gains
from bridge.engine.world import EngineModel, build
from planner.model import Robot
from planner.scene import Scene

#: steps between two measurements the engine's thread takes (2: 500 Hz, five times the bridge's state rate)
MEASURE_EVERY = 2
#: N: a floor's normal force under this is no ground contact (the robot has left the floor)
NO_GROUND = 1.0


class EngineRobot:
    """The Backend on MuJoCo (module docstring)."""

    def __init__(
        self,
        robot: Robot,
        scene: Scene,
        candidates,
        q0: np.ndarray,
        cfg: EngineConfig = EngineConfig(),
        bar_mass: float | None = None,
        q_noise: float = 0.0,
        force_noise: float = 0.0,
        seed: int | None = None,
        fail_after: int | None = None,
    ):
        mass = scene.object_mass if bar_mass is None else float(bar_mass)
        self.cfg, self.joint_names = cfg, robot.joint_names
        self.world: EngineModel = build(
            robot, scene, q0, candidates, mass, supports=cfg.supports, port_friction=cfg.port_friction
        )
        m = self.m = self.world.model
        d = self.d = mujoco.MjData(m)
        d.qpos[:] = self.world.qpos0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        self.gains: Gains = gains(
            self.world.effort, np.diag(M)[self.world.dof], cfg.servo_error, cfg.damping_ratio, m.opt.timestep
        )
        self.z0 = d.xmat[self.world.base].reshape(3, 3)[:, 2].copy()
        # the resistance the hands push the bar against (the scene's drive force, which h_o pays)
        self.resistance = -np.asarray(scene.drive_force, float)
        # (q_des, τ_ff): one tuple, swapped whole, so a step never reads one command's q with another's τ and
        # a command never waits for the engine's lock (whose holder runs at normal priority)
        self.target = (np.array(q0, float), np.zeros(len(q0)))
        self.tau = np.zeros(len(q0))
        self.q_noise, self.force_noise = float(q_noise), float(force_noise)
        self.rng = np.random.default_rng(seed)
        self.interface = FailAfter(fail_after)
        self.lock = threading.Lock()
        self.running = False  # nothing moves before the bridge's first hold or command
        self.streaming = False  # lock-step: a stream drives the engine
        self.streamed = False  # lock-step: a stream has driven it (before, it stands where it settled)
        self.settled = False  # lock-step: the first hold has settled the contacts
        self.stream_t: float | None = None  # the last command's stream time, s
        self.stream_t0 = 0.0  # the engine's time at that stream's start, s
        self.steps = 0
        self.late = 0  # real-time steps that began more than a step late
        self.free_engine_s = self.free_wall_s = 0.0  # engine and wall time while running free: the real-time factor
        self.step_ns = np.zeros(1 << 16, dtype=np.int64)  # the latest steps' cost (ring)
        self.closed = threading.Event()
        self.viewer = None
        if cfg.viewer:
            from mujoco import viewer  # a window: only on request

            self.viewer = viewer.launch_passive(m, d)
        self.latest: Measurement = self._snapshot()  # the engine's state, without sensor noise
        self.thread = threading.Thread(target=self._run, name="mujoco", daemon=True)
        self.thread.start()

    @property
    def lockstep(self) -> bool:
        """Backend.lockstep: the engine advances only with the stream (EngineConfig.lockstep)."""
        return self.cfg.lockstep

    # -- stepping -------------------------------------------------------------
    def _step(self) -> None:
        """One engine step under the servo (called with the lock held)."""
        m, d, w = self.m, self.d, self.world
        q_des, tau_ff = self.target
        self.tau = self.gains.torque(q_des, tau_ff, d.qpos[w.qpos], d.qvel[w.dof])
        d.ctrl[:] = self.tau
        force = self.resistance
        if self.cfg.push and self.stream_t is not None:
            since = d.time - self.stream_t0 - self.cfg.push_at_s
            if 0.0 <= since < self.cfg.push_s:
                force = force + np.array([0.0, self.cfg.push, 0.0])
        d.xfrc_applied[w.bar, :3] = force
        t0 = time.perf_counter_ns()
        mujoco.mj_step(m, d)
        self.step_ns[self.steps % len(self.step_ns)] = time.perf_counter_ns() - t0
        self.steps += 1
        if self.steps % MEASURE_EVERY == 0:
            self.latest = self._snapshot()

    def _run(self) -> None:
        """Real time: one step per timestep of the wall clock, while the engine is running and no stream drives it.

        At normal priority, not the bridge's real-time one (wire.realtime), which its threads inherit: the
        engine stands for the robot, and a robot's simulation must never hold a core or the GIL from the
        bridge's callbacks and watchdog. Measured in benchmarks.physics (paper, whole stack and browser): at
        normal priority real-time factor 0.97, step p99 1.2 ms, the bridge's per-command p99 0.64x the
        quasi-static one's; one real-time priority below the bridge's, 0.88, 2.2 ms, 1.89x and a watchdog
        hold in 1 of 3 motions; at the bridge's own, before its commands stopped taking the engine's lock,
        9.7x and 2 holds in 3.
        """
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))  # 0: this thread, on Linux
        except (PermissionError, OSError, AttributeError):
            pass  # already at normal priority where real time was not granted
        dt = self.m.opt.timestep
        next_t = time.monotonic()
        synced = 0.0
        last = None
        while not self.closed.is_set():
            now = time.monotonic()
            if now < next_t:
                time.sleep(next_t - now)
                continue
            with self.lock:
                free = self.running and not self.streaming and (self.streamed or not self.lockstep)
                if free:
                    self._step()
            if not free:
                next_t, last = time.monotonic() + dt, None
                continue
            if last is not None:  # the wall time between two free steps, against the step's engine time
                self.free_wall_s += now - last
                self.free_engine_s += dt
            last = now
            if now - next_t > dt:
                self.late += 1
            # behind by more than 20 steps: the machine cannot keep up; start again from now, not a burst
            next_t = next_t + dt if now - next_t < 20 * dt else now + dt
            if self.viewer is not None and now - synced > 1 / 30:
                synced = now
                with self.lock:
                    self.viewer.sync()

    # -- the Backend ------------------------------------------------------------
    def command(self, q_des: np.ndarray, tau: np.ndarray, t: float | None = None) -> None:
        """Track q_des with feed-forward tau; in lock-step, advance the engine to the command's stream time t (s)."""
        self.interface.command()
        self.target = (np.array(q_des, float), np.array(tau, float))
        if not self.lockstep:
            if self.stream_t is None:  # a stream's first command: its clock for the push
                self.stream_t0, self.stream_t = self.d.time, 0.0
            self.running = True
            return
        with self.lock:
            self.running = self.streamed = True
            if not self.streaming or self.stream_t is None or t is None:
                self.streaming, self.stream_t, self.stream_t0 = True, t or 0.0, self.d.time - (t or 0.0)
                return
            # a command a little behind the last (the stream taking over from the bridge's ride-through)
            # steps nothing: the engine's time only runs forward
            steps = int(round((t - self.stream_t) / self.m.opt.timestep))
            self.stream_t = max(self.stream_t, t)
            for _ in range(max(steps, 0)):
                self._step()
            self.latest = self._snapshot()

    def hold(self, tau: np.ndarray) -> None:
        """Hold the measured q with this torque and the same servo; the engine runs in real time (in
        lock-step, before the first stream: settles settle_s once, then waits for the first command)."""
        self.interface.check()
        with self.lock:
            self.target = (self.d.qpos[self.world.qpos].copy(), np.array(tau, float))
            self.running, self.streaming, self.stream_t = True, False, None
            if self.lockstep and not self.settled:
                self.settled = True
                for _ in range(int(round(self.cfg.settle_s / self.m.opt.timestep))):
                    self._step()
                self.latest = self._snapshot()

    def measure(self) -> Measurement:
        """The engine's latest state (at most MEASURE_EVERY steps old), with the sensors' noise."""
        self.interface.check()
        m = self.latest
        if self.q_noise == 0 and self.force_noise == 0:
            return m
        q, gamma, forces = m.q, m.gamma, m.contact_forces
        if self.q_noise > 0:
            q = q + self.rng.normal(0.0, self.q_noise, q.shape)
        if self.force_noise > 0:
            noisy = np.maximum(gamma + self.rng.normal(0.0, self.force_noise, gamma.shape) * (gamma > 0), 0.0)
            forces = forces * np.divide(noisy, gamma, out=np.zeros_like(gamma), where=gamma > 0)[:, None]
            gamma = noisy
        return dataclasses.replace(m, q=q, gamma=gamma, contact_forces=forces)

    def _snapshot(self) -> Measurement:
        """What the engine's state measures (module docstring), read from its data by whoever steps it."""
        m, d, w = self.m, self.d, self.world
        k = len(w.supports)
        forces, moments, weights = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros(k)
        ground_f, ground_m = 0.0, np.zeros(2)
        c6 = np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = con.geom1, con.geom2
            mujoco.mj_contactForce(m, d, i, c6)
            f = con.frame.reshape(3, 3).T @ c6[:3]  # on geom2, in the world
            if w.floor in (g1, g2):
                fz = abs(f[2])
                ground_f += fz
                ground_m += fz * con.pos[:2]
                continue
            b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
            for j, (bodies, geoms) in enumerate(w.supports):
                if g1 in geoms and b2 in bodies:
                    on_robot = f
                elif g2 in geoms and b1 in bodies:
                    on_robot = -f
                else:
                    continue
                forces[j] += on_robot
                weights[j] += abs(c6[0])
                moments[j] += abs(c6[0]) * con.pos
        gamma = np.linalg.norm(forces, axis=1)
        points = np.array([moments[j] / weights[j] if weights[j] > 0 else self._support_centre(j) for j in range(k)])
        zmp = ground_m / ground_f if ground_f > NO_GROUND else np.full(2, np.nan)
        q = d.qpos[w.qpos].copy()
        z = d.xmat[w.base].reshape(3, 3)[:, 2]
        return Measurement(
            q=q,
            tau=self.tau.copy(),
            gamma=gamma,
            contact_forces=forces,
            contact_points=points,
            zmp=zmp,
            fzmp=self._fzmp(),
            object=d.xpos[w.bar].copy(),
            hands=np.array([d.site_xpos[s] for s in w.grasps]),
            tilt=math.acos(float(np.clip(z @ self.z0, -1.0, 1.0))),
        )

    def _support_centre(self, j: int) -> np.ndarray:
        geoms = list(self.world.supports[j][1])
        return self.d.geom_xpos[geoms].mean(axis=0) if geoms else np.zeros(3)

    def _fzmp(self) -> np.ndarray:
        """The model's FZMP (module docstring): the floor's centre of pressure under the whole weight and the
        bar's applied force, with no support force: p = (−M_y, M_x) / F_z of their moment M about the origin."""
        m, d = self.m, self.d
        weight = m.body_subtreemass[0] * np.asarray(m.opt.gravity)
        applied = d.xfrc_applied[self.world.bar, :3]
        F = weight + applied
        M = np.cross(d.subtree_com[0], weight) + np.cross(d.xipos[self.world.bar], applied)
        return np.array([M[1], -M[0]]) / -F[2] if F[2] < 0 else np.full(2, np.nan)

    def close(self) -> None:
        self.closed.set()
        self.thread.join(timeout=1.0)
        if self.viewer is not None:
            self.viewer.close()

    # -- for the benchmark and the tests -----------------------------------------
    def step_costs(self) -> np.ndarray:
        """ns, the cost of each of the latest steps (up to 65536)."""
        return self.step_ns[: min(self.steps, len(self.step_ns))].copy()

    def clock(self) -> np.ndarray:
        """[engine s, wall s, steps, late steps, then each of the latest steps' cost in ns]: the real-time
        factor is engine s over wall s of free running (bridge --stats writes it on exit)."""
        return np.concatenate([[self.free_engine_s, self.free_wall_s, self.steps, self.late], self.step_costs()])
