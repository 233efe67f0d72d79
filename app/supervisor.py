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
        )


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

    def goal_color(self) -> tuple[int, int, int]:
        """Grey while planning or idle, green for a feasible preview, red for an infeasible one."""
        with self.lock:
            p = self.preview
            if self.planning or p is None or p.goal_id != self.goal_id:
                return palette.GREY
            return palette.GREEN if p.feasible else palette.RED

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
            self.live = live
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
            if self.preview is not None and self.preview.goal_id == self.goal_id:
                return View.PREVIEW
            return View.IDLE

    def plot_data(self) -> np.ndarray:
        """Columns: t, support force per arm…, ‖τ‖, ‖τ‖ at which a joint saturates, ZMP distance."""
        with self.lock:
            if not self.history:
                return np.zeros((3 + len(self.arms) + 1, 0))
            return np.array(self.history).T
