"""What the supervisor may do, and what the screen shows: the app's rules, with no viser or Zenoh.

The GUI calls these methods from its callbacks and draws what they return; the
service feeds in the messages. The server re-checks every click here, because a
button's `disabled` is only enforced in the browser.

- One browser holds control at a time; "Take control" moves it. Only the holder
  sends goals, approves and resets. Abort and E-stop are for everyone.
- Approve is allowed only for a feasible preview of the current goal, with the
  bridge alive and idle (or holding).
"""

from __future__ import annotations

import enum
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from app import palette
from wire import schema
from wire.schema import MOVING, STOPPED, Mode

#: the live plots keep this many seconds, one sample every PLOT_PERIOD_S
HISTORY_S = 30.0
PLOT_PERIOD_S = 0.05
#: the narrowest y range of each live plot: support force (N), torque (N·m), ZMP distance (m)
MIN_SPAN = (10.0, 10.0, 0.05)


class Verdict(enum.StrEnum):
    """What the current goal's preview says, as the target gizmo shows it."""

    PENDING = "pending"  # planning, or no preview yet
    REACHED = "reached"  # feasible, and the bar ends within the goal tolerance
    SHORT = "short"  # feasible, but the bar ends short: approving it takes a confirmation
    INFEASIBLE = "infeasible"


class View(enum.StrEnum):
    IDLE = "IDLE"
    PLANNING = "PLANNING"
    PREVIEW = "PREVIEW"
    EXECUTING = "EXECUTING"
    HOLD = "HOLD"
    ABORTED = "ABORTED"
    FAULT = "FAULT"


@dataclass(frozen=True)
class Preview:
    """A plan, decoded for drawing."""

    plan_id: str
    digest: str  # of its bytes as they came: what an approval of it names
    goal_id: int
    feasible: bool
    reason: str
    q: np.ndarray  # (W, n)
    gamma: np.ndarray  # (W, k)
    contact_points: np.ndarray  # (W, k, 3)
    contact_forces: np.ndarray  # (W, k, 3)
    zmp: np.ndarray  # (W, 2)
    fzmp: np.ndarray  # (W, 2)
    hands: np.ndarray  # (W, 2, 3)
    status: list[str]
    reasons: list[str]
    phases: list[str]  # "path" | "settle", per waypoint
    goal: np.ndarray  # (2,) m
    goal_tolerance: float  # m
    final_error: float  # m, from where the bar ends to the goal
    closest: np.ndarray  # (2,) m, where the bar ends
    binding: list[str]  # what holds it back, in words

    @property
    def reached(self) -> bool:
        return self.feasible and self.final_error <= self.goal_tolerance

    @property
    def shortfall(self) -> str:
        """A feasible plan's gap to its goal and why, in words; "" when it reaches it."""
        if not self.feasible or self.reached:
            return ""
        why = "; ".join(self.binding) or "no constraint named"
        return f"ends {100 * self.final_error:.1f} cm short of the target: {why}"

    @classmethod
    def of(cls, plan: schema.Plan, n: int, k: int, digest: str = "") -> Preview:
        u = schema.unpack
        ws = plan.waypoints
        return cls(
            plan_id=plan.plan_id,
            digest=digest,
            goal_id=plan.goal_id,
            feasible=plan.feasible,
            reason=plan.reason,
            q=np.array([u(w.q, n, "q") for w in ws]).reshape(len(ws), n),
            gamma=np.array([u(w.gamma, k, "gamma") for w in ws]).reshape(len(ws), k),
            contact_points=np.array([u(w.contact_points, (k, 3), "contact_points") for w in ws]).reshape(len(ws), k, 3),
            contact_forces=np.array([u(w.contact_forces, (k, 3), "contact_forces") for w in ws]).reshape(len(ws), k, 3),
            zmp=np.array([u(w.zmp, 2, "zmp") for w in ws]).reshape(len(ws), 2),
            fzmp=np.array([u(w.fzmp, 2, "fzmp") for w in ws]).reshape(len(ws), 2),
            hands=np.array([u(w.hands, (2, 3), "hands") for w in ws]).reshape(len(ws), 2, 3),
            status=[w.status for w in ws],
            reasons=[w.reason for w in ws],
            phases=[w.phase for w in ws],
            goal=u(plan.goal, 2, "goal"),
            goal_tolerance=plan.goal_tolerance,
            final_error=plan.final_error,
            closest=u(plan.closest, 2, "closest"),
            binding=list(plan.binding),
        )


@dataclass(frozen=True)
class Reach:
    """The planner's reach map, decoded: where the bar can be put from the configuration it was built from."""

    map_id: int
    xs: np.ndarray  # (nx,) m
    ys: np.ndarray  # (ny,) m
    verdict: np.ndarray  # (nx, ny): 0 reached, 1 short, 2 no safe plan
    seconds: float

    @classmethod
    def of(cls, m: schema.ReachMap) -> Reach:
        nx, ny = len(m.xs) // 8, len(m.ys) // 8
        u = schema.unpack
        return cls(m.map_id, u(m.xs, nx, "xs"), u(m.ys, ny, "ys"), u(m.verdict, (nx, ny), "verdict").astype(int), m.seconds)


@dataclass(frozen=True)
class Live:
    """The bridge's latest state, decoded."""

    mode: Mode
    q: np.ndarray
    tau: np.ndarray
    gamma: np.ndarray
    contact_points: np.ndarray
    contact_forces: np.ndarray
    zmp: np.ndarray
    fzmp: np.ndarray
    zmp_distance: float
    hands: np.ndarray
    object: np.ndarray  # (3,) m, the bar's centre
    plan_id: str
    fault: str
    last_reject: str
    rejected: int
    stamp_ns: int

    @classmethod
    def of(cls, st: schema.State, n: int, k: int) -> Live:
        u = schema.unpack
        return cls(
            mode=st.mode,
            q=u(st.q, n, "q"),
            tau=u(st.tau, n, "tau"),
            gamma=u(st.gamma, k, "gamma"),
            contact_points=u(st.contact_points, (k, 3), "contact_points"),
            contact_forces=u(st.contact_forces, (k, 3), "contact_forces"),
            zmp=u(st.zmp, 2, "zmp"),
            fzmp=u(st.fzmp, 2, "fzmp"),
            zmp_distance=st.zmp_distance,
            hands=u(st.hands, (2, 3), "hands"),
            object=u(st.object, 3, "object"),
            plan_id=st.plan_id,
            fault=st.fault,
            last_reject=st.last_reject,
            rejected=st.rejected,
            stamp_ns=st.stamp_ns,
        )


class Supervisor:
    def __init__(
        self,
        joint_names: list[str],
        contact_arms: list[str],
        effort_limit: np.ndarray,
        who: str = "app",
        plot_period: float = PLOT_PERIOD_S,
    ):
        self.n, self.k = len(joint_names), len(contact_arms)
        self.arms = sorted(set(contact_arms), key=contact_arms.index)
        self.contact_arms = contact_arms
        self.effort_limit = np.asarray(effort_limit, float)
        self.who = who
        self.lock = threading.RLock()
        self.owner: str | None = None
        self.goal_id = 0
        self.goal: np.ndarray | None = None
        self.planning = False
        self.preview: Preview | None = None
        self.approved_id = ""  # a preview is approved once; after that it is history
        self.executing_id = ""  # the approved plan the bridge was seen executing
        self.done: tuple[str, np.ndarray] | None = None  # the last plan executed to its end, and where the bar ended
        self.reach: Reach | None = None
        self.live: Live | None = None
        self.alive = {"planner": False, "bridge": False}
        self.last_status = ""
        self.history: deque = deque()
        self.plot_period = plot_period
        self._t0 = time.monotonic()

    # -- control ---------------------------------------------------------------
    def connected(self, client: str) -> None:
        with self.lock:
            if self.owner is None:
                self.owner = client

    def disconnected(self, client: str) -> None:
        with self.lock:
            if self.owner == client:
                self.owner = None

    def take_control(self, client: str) -> None:
        with self.lock:
            self.owner = client

    def _refuse_observer(self, client: str) -> str:
        if self.owner != client:
            holder = "nobody" if self.owner is None else f"browser {self.owner}"
            return f"this browser is an observer ({holder} holds control): press Take control first"
        return ""

    # -- goals, previews, approval ---------------------------------------------------
    def release_goal(self, client: str, xy) -> schema.Goal | str:
        """The Goal to send for a gizmo released at xy, or why none is sent."""
        with self.lock:
            refused = self._refuse_observer(client)
            if refused:
                return refused
            xy = np.asarray(xy, float).ravel()
            if xy.shape != (2,) or not np.all(np.isfinite(xy)):
                return f"the target must be two finite numbers, got {xy.tolist()}"
            if self.live is not None and self.live.mode in MOVING:
                return "a plan is executing: wait for it, or abort it, before setting a new target"
            self.goal_id += 1
            self.goal, self.planning, self.preview = xy, True, None
            return schema.Goal(goal_id=self.goal_id, stamp_ns=time.time_ns(), target=schema.pack(xy), who=f"{self.who}:{client}")

    def replan(self, client: str) -> schema.Goal | str:
        """The current goal again, as a new goal, planned from where the robot is now (after an abort, a hold, a reset)."""
        with self.lock:
            if self.goal is None:
                return "no target yet: drag the target and release it"
            if self.live is not None and self.live.mode in schema.LATCHED:
                return f"the bridge is {self.live.mode}: reset it first, then replan"
            return self.release_goal(client, self.goal)

    def replan_check(self, client: str) -> tuple[bool, str]:
        with self.lock:
            refused = self._refuse_observer(client)
            if refused or self.goal is None or self.planning:
                return False, refused or "nothing to replan"
            if self.live is None or self.live.mode in MOVING or self.live.mode in schema.LATCHED:
                return False, "the bridge is not holding or idle"
            return True, "replan"

    def on_plan(self, plan: schema.Plan, digest: str = "") -> bool:
        """Take a preview (with the digest of its bytes) if it is for the current goal; older ones are dropped."""
        with self.lock:
            if plan.goal_id != self.goal_id:
                return False
            self.preview = Preview.of(plan, self.n, self.k, digest)
            self.planning = False
            return True

    def approve_check(self, client: str) -> tuple[bool, str]:
        """May this browser approve now? (enabled state of the button, and the server's own check)"""
        with self.lock:
            refused = self._refuse_observer(client)
            if refused:
                return False, refused
            if not self.alive["bridge"]:
                return False, "the bridge is not alive"
            if self.planning:
                return False, "planning the current goal"
            p = self.preview
            if p is None:
                return False, "no preview: drag the target and release it"
            if p.goal_id != self.goal_id:
                return False, "the preview is not for the current goal"
            if not p.feasible:
                return False, f"the preview is not feasible: {p.reason}"
            if p.plan_id == self.approved_id:
                return False, f"plan {p.plan_id} was already approved: drag a new target"
            if self.live is not None and self.live.mode not in (Mode.IDLE, Mode.HOLD):
                return False, f"the bridge is {self.live.mode}"
            return True, f"approve plan {p.plan_id}"

    def approved(self, plan_id: str) -> None:
        with self.lock:
            self.approved_id = plan_id

    def reset_check(self, client: str) -> tuple[bool, str]:
        with self.lock:
            refused = self._refuse_observer(client)
            if refused:
                return False, refused
            if self.live is None or self.live.mode not in STOPPED:
                return False, "nothing to reset"
            return True, "reset"

    def verdict(self) -> Verdict:
        with self.lock:
            p = self.preview
            if self.planning or p is None or p.goal_id != self.goal_id:
                return Verdict.PENDING
            if not p.feasible:
                return Verdict.INFEASIBLE
            return Verdict.REACHED if p.reached else Verdict.SHORT

    def goal_color(self) -> tuple[int, int, int]:
        """Grey while planning or idle; green when the preview reaches the target, amber when it is safe
        but ends short, red when it is infeasible."""
        return {
            Verdict.PENDING: palette.GREY,
            Verdict.REACHED: palette.GREEN,
            Verdict.SHORT: palette.AMBER,
            Verdict.INFEASIBLE: palette.RED,
        }[self.verdict()]

    def confirm_text(self) -> str:
        """What approving the preview must be confirmed with, in words; "" when it reaches the target."""
        with self.lock:
            p = self.preview
            return "" if p is None else p.shortfall

    def on_reach(self, m: schema.ReachMap) -> None:
        with self.lock:
            self.reach = Reach.of(m)

    def failure_text(self) -> str:
        """Why the current goal is infeasible, naming the constraint; "" when it is not."""
        with self.lock:
            p = self.preview
            if p is None or p.feasible or p.goal_id != self.goal_id:
                return ""
            failed = [f"waypoint {i}: {r}" for i, (s, r) in enumerate(zip(p.status, p.reasons)) if s != "solved"]
            return "; ".join(failed) or p.reason

    # -- live state ------------------------------------------------------------------
    def on_state(self, st: schema.State) -> None:
        live = Live.of(st, self.n, self.k)
        t = time.monotonic() - self._t0
        per_arm = [
            float(sum(np.linalg.norm(f) for f, a in zip(live.contact_forces, self.contact_arms) if a == arm)) for arm in self.arms
        ]
        use = float(np.max(np.abs(live.tau) / self.effort_limit))
        norm = float(np.linalg.norm(live.tau))
        with self.lock:
            was, self.live = self.live, live
            if live.mode in MOVING and live.plan_id == self.approved_id:
                self.executing_id = live.plan_id
            if self.executing_id and live.mode == Mode.IDLE and was is not None and was.mode in MOVING:
                # the approved plan ran to its end: done, and its ghost stops
                self.done, self.executing_id = (self.executing_id, live.object[:2]), ""
            if self.history and t - self.history[-1][0] < self.plot_period:
                return
            self.history.append((t, *per_arm, norm, norm / use if use > 0 else np.nan, live.zmp_distance))
            while self.history and self.history[0][0] < t - HISTORY_S:
                self.history.popleft()

    def on_alive(self, process: str, alive: bool) -> None:
        with self.lock:
            if process in self.alive:
                self.alive[process] = alive

    def on_status(self, st: schema.Status) -> None:
        with self.lock:
            self.last_status = f"{st.process}: {st.text}"

    def view(self) -> View:
        with self.lock:
            mode = self.live.mode if self.live else Mode.IDLE
            if mode in MOVING:
                return View.EXECUTING
            if mode in STOPPED:
                return View(mode)
            if self.planning:
                return View.PLANNING
            p = self.preview
            if p is not None and p.goal_id == self.goal_id and not (self.done and self.done[0] == p.plan_id):
                return View.PREVIEW
            return View.IDLE

    def outcome(self) -> str:
        """Where the last executed plan left the bar, and how far from its target; "" before one."""
        with self.lock:
            if self.done is None:
                return ""
            plan_id, (x, y) = self.done
            p = self.preview if self.preview is not None and self.preview.plan_id == plan_id else None
            if p is None:
                return f"plan {plan_id} executed: the bar ended at ({x:.3f}, {y:.3f})"
            gap = float(np.linalg.norm(self.done[1] - p.goal))
            return f"plan {plan_id} executed: the bar ended at ({x:.3f}, {y:.3f}), {100 * gap:.1f} cm from the target"

    def plot_ranges(self) -> list[tuple[float, float]]:
        """A y range per plot (forces, torque, ZMP), padded, never narrower than its MIN_SPAN: a
        value that stays constant is drawn as a line, not on an axis labelled "19.29 19.29 19.29"."""
        d = self.plot_data()
        arms = len(self.arms)
        groups = [d[1 : 1 + arms], d[1 + arms : 3 + arms], d[3 + arms : 4 + arms]]
        out = []
        for rows, span in zip(groups, MIN_SPAN):
            values = rows[np.isfinite(rows)] if rows.size else np.zeros(0)
            lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, span)
            pad = max(span - (hi - lo), 0.0) / 2 + 0.05 * (hi - lo)
            lo, hi = lo - pad, hi + pad
            shift = max(-lo, 0.0)  # all three are magnitudes: the axis starts at 0 at the lowest
            out.append((lo + shift, hi + shift))
        return out

    def plot_data(self) -> np.ndarray:
        """Columns: t, support force per arm…, ‖τ‖, ‖τ‖ at which a joint saturates, ZMP distance."""
        with self.lock:
            if not self.history:
                return np.zeros((3 + len(self.arms) + 1, 0))
            return np.array(self.history).T
