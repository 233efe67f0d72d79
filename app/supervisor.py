"""What the supervisor may do, and what the screen shows: the app's rules, with no viser or Zenoh.

The GUI calls these methods from its callbacks and draws what they return; the
service feeds in the messages. The server re-checks every click here, because a
button's `disabled` is only enforced in the browser.

- Every browser is a logged-in user (app.users), as `people(client)` says at each
  click: a supervisor or an observer. A browser whose login ended is nobody, and
  commands nothing but Abort and E-STOP.
- One browser holds control at a time. Only the holder sends goals, approves,
  replans and resets. Abort and E-STOP are for every browser, always.
- Control: a supervisor's browser takes it on connecting when nobody holds it (the
  one-supervisor case needs no extra click); an observer's never does. "Take control"
  moves it to another supervisor's browser when nobody holds it, or another browser
  of the same user holds it; from another supervisor it takes that supervisor's
  "Release control", or an override, which the GUI confirms and records on `status`
  ("override: B took control from A"). A holder whose login ended holds nothing.
- Approve is allowed only for a feasible preview of the current goal, with the
  bridge alive and idle (or holding).
- A `state` whose `seq` is not above the last one shown is not shown: it is flagged
  (a second publisher on `state`, or a bridge replaying). A restarted bridge starts
  again at 0, so the count starts again when the bridge's liveliness token comes back.
"""

from __future__ import annotations

import enum
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app import palette
from app.users import Role, User
from wire import schema
from wire.schema import MOVING, STOPPED, Mode

#: the live plots keep this many seconds, one sample every PLOT_PERIOD_S
HISTORY_S = 30.0
PLOT_PERIOD_S = 0.05
#: m the gizmo moves, mid-drag, before another drag goal goes out: under it, the same preview
DRAG_STEP_M = 0.002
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

    def zmp_at(self, phase: float) -> np.ndarray:
        """(2,) m: the planned ZMP at a stream's phase, linear between waypoints (phase k is waypoint k − 1).

        The path starts at the measured start_q, whose ZMP the plan does not carry: before
        waypoint 0 (phase < 1, usually a tiny move) this is waypoint 0's; past the end, the last's.
        """
        at = np.arange(1, len(self.zmp) + 1)
        return np.array([np.interp(phase, at, self.zmp[:, i]) for i in range(2)])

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
    phase: float  # along the approved plan's path: 0 at its start_q, k at waypoint k − 1
    tilt: float  # rad, ≥ 0: the base's tilt from its starting orientation
    riding: bool  # the stream went quiet: the bridge follows the verified plan alone
    ridden_ms: float  # ms, that ride-through so far (or the last one's length)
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
            phase=st.phase,
            tilt=st.tilt,
            riding=st.riding,
            ridden_ms=st.ridden_ms,
            object=u(st.object, 3, "object"),
            plan_id=st.plan_id,
            fault=st.fault,
            last_reject=st.last_reject,
            rejected=st.rejected,
            stamp_ns=st.stamp_ns,
        )


#: who a browser (by client id) is logged in as, now; None for nobody
People = Callable[[str], User | None]


@dataclass(frozen=True)
class Control:
    """The answer to a control request."""

    ok: bool
    #: done: the event, in words, for `status` and the log ("" for nothing to record); refused: why
    text: str
    #: refused because this other supervisor holds control: an override (confirmed) may take it
    holder: User | None = None


@dataclass(frozen=True)
class SeqWarning:
    """States not shown because their seq did not go up: how many, and the last of them."""

    count: int
    seq: int  # the last refused state's
    after: int  # the seq shown before it
    at: float  # monotonic s

    def text(self, now: float) -> str:
        how = "repeats" if self.seq == self.after else "goes backwards from"
        return (
            f"**{self.count} bridge state(s) not shown**: seq {self.seq} {how} seq {self.after} "
            f"({now - self.at:.0f} s ago). Another publisher on `state`?"
        )


def _nobody(_client: str) -> User | None:
    return None


class Supervisor:
    def __init__(
        self,
        joint_names: list[str],
        contact_arms: list[str],
        effort_limit: np.ndarray,
        who: str = "app",
        plot_period: float = PLOT_PERIOD_S,
        people: People = _nobody,
    ):
        self.n, self.k = len(joint_names), len(contact_arms)
        self.arms = sorted(set(contact_arms), key=contact_arms.index)
        self.contact_arms = contact_arms
        self.effort_limit = np.asarray(effort_limit, float)
        self.who = who  # the process: the `who` of a browser that is nobody (its Abort still goes out)
        self.people = people
        self.lock = threading.RLock()
        self.owner: str | None = None  # the browser (client id) holding control
        self.holder: User | None = None  # its user, when it took control
        self.browsers: list[str] = []  # connected, the oldest first
        self.ended: list[str] = []  # control changes no click made (a holder's login ended), to record
        self.last_seq: int | None = None  # of the last state shown
        self.seq_warning: SeqWarning | None = None
        self.goal_id = 0
        self.goal: np.ndarray | None = None
        self.adopted: np.ndarray | None = None  # a goal this app did not send, taken with its preview (on_plan)
        self.planning = False
        self.preview: Preview | None = None
        #: the drag goals sent and not yet answered: a preview of one, newer than the one shown, is drawn
        #: while the current goal is planned (the ghost follows the mouse), never approved
        self.drags: set[int] = set()
        self._dragged: np.ndarray | None = None  # (2,) m, the target of the last drag goal
        self.dragging = False  # the current goal is a drag goal: its preview is drawn, never approved
        #: a drag is under way: from its "start" to its release. A gizmo update that comes after the
        #: release (viser's callbacks are not ordered) sends nothing, so the released goal stays current
        self._drag_open = False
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

    # -- who, and control -------------------------------------------------------------
    def person(self, client: str) -> User | None:
        """Who this browser is logged in as now (checked at every click, not remembered)."""
        return self.people(client)

    def who_of(self, client: str) -> str:
        """The name a browser's messages carry as `who`: its user's; `<process>:<client>` for nobody."""
        me = self.person(client)
        return me.name if me is not None else f"{self.who}:{client}"

    def _active_holder(self) -> User | None:
        """The holder, while its browser is still logged in as a supervisor; else nobody holds control."""
        if self.owner is None:
            return None
        now = self.person(self.owner)
        if now is None or now.role is not Role.SUPERVISOR:
            name = self.holder.name if self.holder else f"browser {self.owner}"
            self.ended.append(f"control: {name}'s login ended (expired, or the user was removed): nobody holds control")
            self.owner = self.holder = None
            return None
        return self.holder

    def changes(self) -> list[str]:
        """The control changes since the last call that no click made, for the record."""
        with self.lock:
            out, self.ended = self.ended, []
            return out

    def holder_text(self) -> str:
        with self.lock:
            holder = self._active_holder()
            return "nobody" if holder is None else f"{holder.name} (browser {self.owner})"

    def connected(self, client: str) -> Control:
        """A browser connected: a supervisor's takes control when nobody holds it."""
        with self.lock:
            if client not in self.browsers:
                self.browsers.append(client)
            me = self.person(client)
            if me is None or me.role is not Role.SUPERVISOR or self._active_holder() is not None:
                return Control(False, "")
            self.owner, self.holder = client, me
            return Control(True, f"control: {me.name} took control (browser {client}; nobody held it)")

    def disconnected(self, client: str) -> Control:
        """A browser closed. The holder's control passes to its user's newest other browser, if one is
        connected: a reload opens the new page before the old one closes, and must not drop control."""
        with self.lock:
            if client in self.browsers:
                self.browsers.remove(client)
            if self.owner != client:
                return Control(False, "")
            name = self.holder.name if self.holder else f"browser {client}"
            for other in reversed(self.browsers):
                them = self.person(other)
                if them is not None and them.role is Role.SUPERVISOR and them.name == name:
                    self.owner, self.holder = other, them
                    return Control(True, f"control: {name}'s browser {client} closed: {name}'s browser {other} holds control")
            self.owner = self.holder = None
            return Control(True, f"control: {name}'s browser {client} closed: nobody holds control")

    def _supervisor(self, client: str) -> tuple[User | None, str]:
        """This browser's user when it is a logged-in supervisor, or why it is not."""
        me = self.person(client)
        if me is None:
            return None, "this browser's login ended (expired, or its user was removed): open a new login link"
        if me.role is not Role.SUPERVISOR:
            return None, f"{me.name} is an observer: observers command nothing but Abort and E-STOP"
        return me, ""

    def _may_take(self, client: str) -> tuple[User | None, str]:
        """The user taking control, or why this browser may not."""
        me, why = self._supervisor(client)
        if me is not None and self.owner == client:
            return None, f"{me.name} holds control already"
        return me, why

    def take_control(self, client: str) -> Control:
        """Control to this browser, when its user may have it without an override."""
        with self.lock:
            me, why = self._may_take(client)
            if me is None:
                return Control(False, why)
            holder = self._active_holder()
            if holder is not None and holder.name != me.name:
                return Control(False, f"{holder.name} holds control: ask {holder.name} to release it, or override", holder=holder)
            self.owner, self.holder = client, me
            return Control(True, f"control: {me.name} took control (browser {client})")

    def override(self, client: str, holder: User) -> Control:
        """Control to this browser from `holder` (the supervisor the confirmation named), without their release."""
        with self.lock:
            me, why = self._may_take(client)
            if me is None:
                return Control(False, why)
            now = self._active_holder()
            if now != holder:
                shown = "nobody" if now is None else now.name
                return Control(False, f"control is no longer {holder.name}'s ({shown} holds it): look again")
            self.owner, self.holder = client, me
            return Control(True, f"override: {me.name} took control from {holder.name} (browser {client})")

    def release_control(self, client: str) -> Control:
        with self.lock:
            if self.owner != client:
                return Control(False, f"this browser does not hold control ({self.holder_text()} holds it)")
            name = self.holder.name if self.holder else f"browser {client}"
            self.owner = self.holder = None
            return Control(True, f"control: {name} released control")

    def _may_not_command(self, client: str) -> str:
        """Why this browser may not command (goals, approve, replan, reset); "" when it may."""
        me, why = self._supervisor(client)
        if me is not None and self.owner != client:
            return f"{me.name} does not hold control ({self.holder_text()} holds it): press Take control first"
        return why

    # -- goals, previews, approval ---------------------------------------------------
    def drag_goal(self, client: str, xy) -> schema.Goal | None:
        """The drag Goal to send for the gizmo under the mouse at xy, mid-drag, or None: none for a move
        under DRAG_STEP_M, and none from a browser that may not command (its release says why).
        No time throttle: viser sends at most ~20 updates a second, and the planner plans only the newest."""
        with self.lock:
            if not self._drag_open:
                return None
            xy = np.asarray(xy, float).ravel()
            if self._dragged is not None and xy.shape == (2,) and np.linalg.norm(xy - self._dragged) < DRAG_STEP_M:
                return None
            goal = self.release_goal(client, xy, drag=True)
            if isinstance(goal, str):
                return None
            self._dragged = xy
            self.drags.add(goal.goal_id)
            return goal

    def begin_drag(self) -> None:
        """A drag of the gizmo starts: its updates may send drag goals until its release."""
        with self.lock:
            self._drag_open = True

    def release_goal(self, client: str, xy, drag: bool = False) -> schema.Goal | str:
        """The Goal to send for a gizmo released at xy (a drag goal mid-drag: `drag_goal`), or why none is sent.

        The preview shown stays (drawn, never approvable) until the new goal's comes: a release
        where the drag already planned is answered from that plan at once (planner_service)."""
        with self.lock:
            refused = self._may_not_command(client)
            if refused:
                return refused
            xy = np.asarray(xy, float).ravel()
            if xy.shape != (2,) or not np.all(np.isfinite(xy)):
                return f"the target must be two finite numbers, got {xy.tolist()}"
            if self.live is not None and self.live.mode in MOVING:
                return "a plan is executing: wait for it, or abort it, before setting a new target"
            self.goal_id += 1
            self.goal, self.planning, self.dragging = xy, True, drag
            if not drag:
                self._dragged, self._drag_open = None, False
            who = self.who_of(client)
            return schema.Goal(goal_id=self.goal_id, stamp_ns=time.time_ns(), target=schema.pack(xy), who=who, drag=drag)

    def replan(self, client: str) -> schema.Goal | str:
        """The current goal again, as a new goal, planned from where the robot is now (after an abort, a hold, a reset)."""
        with self.lock:
            ok, why = self.replan_check(client)
            return self.release_goal(client, self.goal) if ok else why

    def replan_check(self, client: str) -> tuple[bool, str]:
        """Whether this browser may replan now (Replan's button is enabled by it), or why not."""
        with self.lock:
            refused = self._may_not_command(client)
            if refused:
                return False, refused
            if self.goal is None:
                return False, "no target yet: drag the target and release it"
            if self.planning:
                return False, "the target is being planned: wait for its preview"
            if self.live is None:
                return False, "no state from the bridge yet"
            if self.live.mode in schema.LATCHED:
                return False, f"the bridge is {self.live.mode}: reset it first, then replan"
            if self.live.mode in MOVING:
                return False, "a plan is executing: wait for it, or abort it, before replanning"
            return True, "replan"

    def on_plan(self, plan: schema.Plan, digest: str = "") -> bool:
        """Take a preview (with the digest of its bytes) if it is for the current goal; older ones are dropped.

        Before this app has a goal of its own (it started, or was restarted, after the goal
        was sent) the preview is the present: its goal becomes the current goal, the next
        one this app sends is numbered after it, and the gizmo goes to it (`adopted`).
        """
        with self.lock:
            adopt = self.goal is None and not self.planning
            shown = self.preview.goal_id if self.preview is not None else 0
            dragged = plan.goal_id in self.drags and shown < plan.goal_id < self.goal_id
            if not adopt and not dragged and plan.goal_id != self.goal_id:
                return False
            preview = Preview.of(plan, self.n, self.k, digest)  # first: a plan that does not decode changes nothing
            if adopt:
                goal = schema.unpack(plan.goal, 2, "plan goal")
                self.goal_id, self.goal, self.adopted = plan.goal_id, goal, goal
            self.preview = preview
            self.drags = {i for i in self.drags if i > plan.goal_id}
            self.planning = plan.goal_id != self.goal_id
            return True

    def drawn_preview(self) -> Preview | None:
        """The preview the 3-D view draws: the current goal's, else the last one taken (mid-drag the newest
        drag goal's, on_plan) until the current goal's comes; none once it has been executed."""
        with self.lock:
            p, done = self.preview, self.done
            if p is None or (done is not None and done[0] == p.plan_id):
                return None
            return p

    def take_adopted(self) -> np.ndarray | None:
        """(2,) m: the goal of a preview taken as the present since the last call (the gizmo goes there), or None."""
        with self.lock:
            goal, self.adopted = self.adopted, None
            return goal

    def approve_check(self, client: str) -> tuple[bool, str]:
        """May this browser approve now? (enabled state of the button, and the server's own check)"""
        with self.lock:
            refused = self._may_not_command(client)
            if refused:
                return False, refused
            if not self.alive["bridge"]:
                return False, "the bridge is not alive"
            if self.dragging:
                return False, "the target is being dragged: release it, and its plan is the one to approve"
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
            refused = self._may_not_command(client)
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
    def on_state(self, st: schema.State) -> bool:
        """Take the bridge's state; False (and a warning, not drawn) when its seq does not go up."""
        live = Live.of(st, self.n, self.k)  # first: a state that does not decode changes nothing, its seq included
        t = time.monotonic() - self._t0
        per_arm = [
            float(sum(np.linalg.norm(f) for f, a in zip(live.contact_forces, self.contact_arms) if a == arm)) for arm in self.arms
        ]
        use = float(np.max(np.abs(live.tau) / self.effort_limit))
        norm = float(np.linalg.norm(live.tau))
        with self.lock:
            if self.last_seq is not None and st.seq <= self.last_seq:
                # the bridge counts up from 0 and never repeats one: this came from another sender, or is old
                count = self.seq_warning.count + 1 if self.seq_warning else 1
                self.seq_warning = SeqWarning(count, st.seq, self.last_seq, time.monotonic())
                return False
            self.last_seq = st.seq
            was, self.live = self.live, live
            if live.mode in MOVING and live.plan_id == self.approved_id:
                self.executing_id = live.plan_id
            if self.executing_id and live.mode == Mode.IDLE and was is not None and was.mode in MOVING:
                # the approved plan ran to its end: done, and its ghost stops
                self.done, self.executing_id = (self.executing_id, live.object[:2]), ""
            if self.history and t - self.history[-1][0] < self.plot_period:
                return True
            self.history.append((t, *per_arm, norm, norm / use if use > 0 else np.nan, live.zmp_distance))
            while self.history and self.history[0][0] < t - HISTORY_S:
                self.history.popleft()
            return True

    def on_alive(self, process: str, alive: bool) -> None:
        with self.lock:
            if process == "bridge" and alive and not self.alive["bridge"]:
                # a bridge (re)started: its seq starts again at 0
                self.last_seq, self.seq_warning = None, None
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

    def planned_zmp(self) -> np.ndarray | None:
        """(2,) m: where the approved plan puts the ZMP at the bridge's phase, while the bridge follows it; else None."""
        with self.lock:
            live, p = self.live, self.preview
            if live is None or live.mode not in MOVING or p is None or p.plan_id != live.plan_id:
                return None
            return p.zmp_at(live.phase)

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

    def plot_ranges(self, d: np.ndarray | None = None) -> list[tuple[float, float]]:
        """A y range per plot (forces, torque, ZMP) of `d` (default: `plot_data()`), padded, never narrower than its
        MIN_SPAN: a value that stays constant is drawn as a line, not on an axis labelled "19.29 19.29 19.29"."""
        d = self.plot_data() if d is None else d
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
