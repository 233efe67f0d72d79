"""Every message that crosses Zenoh.

This is the wire contract between app, planner, bridge and recorder; the physics
never imports it, and it imports no Zenoh (the keys are wire.keys, the encodings
and sessions wire.session).

- Each message is a msgspec Struct encoded as msgpack, so any msgpack library
  (C++, JS, Rust) can read it.
- Each carries `version`. A receiver reads the version first and refuses any other
  with a message that names both, before looking at the fields.
- Arrays travel as little-endian float64 bytes (`pack` / `unpack`). Each message
  declares every array's shape (`SHAPES`), in numbers or in its dimensions: n
  joints, k contact candidates. `decode` checks every array against it, and
  bounds every string, list and number (msgspec's constraints), so a message that
  decodes is one a receiver can index without another check.
- Strings are bounded: names (who, plan ids, joints) 64 characters, texts
  (reasons, faults) 1 KiB; a sender clips its own text (`clip`).
- A plan is identified by the digest of its bytes (`digest`): the approval names
  the content the supervisor saw, not only its id.
- The Zenoh encoding names the schema: `application/msgpack;glovebox.Command/2`.
- Times are `time.time_ns()`: wall clock, so that processes on different machines
  compare stamps (keep their clocks synchronised, e.g. by PTP, when deployed).
"""

from __future__ import annotations

import enum
import hashlib
import math
from typing import Annotated, ClassVar

import msgspec
import numpy as np

from wire.errors import WireError

VERSION = 2

#: the most joints, contact candidates and waypoints a message may carry: above any
#: robot and path this product plans (Valkyrie's arms and torso are 17 joints; a
#: 40 cm path with its settle phase is under 40 waypoints), and small enough that
#: the largest legal message fits Zenoh's limit (wire.session.MAX_MESSAGE)
MAX_JOINTS = 32
MAX_CONTACTS = 16
MAX_WAYPOINTS = 128
MAX_NAME = 64
MAX_TEXT = 1024
#: the fastest command stream (Hz)
MAX_RATE_HZ = 1000.0

Name = Annotated[str, msgspec.Meta(max_length=MAX_NAME)]
Text = Annotated[str, msgspec.Meta(max_length=MAX_TEXT)]
#: a SHA-256 in hex
Digest = Annotated[str, msgspec.Meta(pattern="^[0-9a-f]{64}$")]
Count = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
Stamp = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]  # ns
#: float64 bytes: 4096 numbers at most, above any array a message declares
Array = Annotated[bytes, msgspec.Meta(max_length=8 * 4096)]
Phase = Annotated[float, msgspec.Meta(ge=0.0, le=float(MAX_WAYPOINTS))]
#: rad, the angle between two directions: a NaN or infinity fails the bounds
Angle = Annotated[float, msgspec.Meta(ge=0.0, le=math.pi)]


class Mode(enum.StrEnum):
    """The bridge's mode, as `state` carries it.

    - IDLE: no approved plan; the robot holds where it is.
    - ARMED: a plan was approved; waiting for its first command.
    - EXECUTING: streaming the approved plan.
    - HOLD: the stream stopped unsafely (watchdog, planner lost); the robot holds
      the last safe configuration until a new approval or a reset.
    - ABORTED: an operator abort, latched until an explicit reset.
    - FAULT: the measured ZMP left the safe circle; latched until an explicit reset.
    """

    IDLE = "IDLE"
    ARMED = "ARMED"
    EXECUTING = "EXECUTING"
    HOLD = "HOLD"
    ABORTED = "ABORTED"
    FAULT = "FAULT"


#: the modes in which the robot follows an approved plan
MOVING = (Mode.ARMED, Mode.EXECUTING)
#: the modes that hold until an explicit reset
LATCHED = (Mode.ABORTED, Mode.FAULT)
#: the modes that stop a plan short of its end
STOPPED = (Mode.HOLD, *LATCHED)


class Message(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    version: int = VERSION
    SCHEMA: ClassVar[str] = ""
    #: each array field's shape, in numbers and in the message's dimensions (n, k)
    SHAPES: ClassVar[dict[str, tuple]] = {}
    #: dimensions the message declares by a list's length, e.g. {"n": "joint_names"}
    DIMS: ClassVar[dict[str, str]] = {}
    #: bytes: more than the largest legal message of the class takes (tests/wire/test_schema.py);
    #: a receiver refuses a bigger payload before it copies it out of Zenoh
    MAX_BYTES: ClassVar[int] = 8 << 10


class Goal(Message):
    """key `goal`: the supervisor's target for the bar's centre."""

    SCHEMA = "glovebox.Goal"
    SHAPES = {"target": (2,)}
    MAX_BYTES = 1 << 10
    goal_id: Count
    stamp_ns: Stamp
    target: Array  # (2,) x, y in m, world frame
    who: Name = ""
    #: True while the supervisor still drags: a goal to preview under the mouse, whose plan a newer
    #: drag goal does not cut short (the newest is planned next); False on release, which cuts any
    drag: bool = False


Short = Annotated[str, msgspec.Meta(max_length=16)]


class PlanWaypoint(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    SHAPES: ClassVar[dict[str, tuple]] = {
        "q": ("n",),
        "tau": ("n",),
        "gamma": ("k",),
        "contact_points": ("k", 3),
        "contact_forces": ("k", 3),
        "zmp": (2,),
        "fzmp": (2,),
        "object": (3,),
        "object_desired": (2,),
        "hands": (2, 3),
    }
    index: Annotated[int, msgspec.Meta(ge=0, lt=MAX_WAYPOINTS)]
    status: Short  # "solved" | "failed"
    phase: Short  # "path" | "settle": of the path to the goal, or of the settle phase after it
    reason: Text
    q: Array  # (n,) rad
    tau: Array  # (n,) N·m, Eq. 10
    gamma: Array  # (k,) N, one per contact candidate
    contact_points: Array  # (k, 3) m, where each candidate's force acts on the link
    contact_forces: Array  # (k, 3) N, force on the robot
    zmp: Array  # (2,) m
    fzmp: Array  # (2,) m
    object: Array  # (3,) m, the bar's centre
    object_desired: Array  # (2,) m
    hands: Array  # (2, 3) m, where each palm holds the bar


class Plan(Message):
    """key `plan`: a preview. Only a feasible plan may be approved, and only by its digest.

    A feasible plan may end short of its goal: it says by how much (final_error), where
    (closest), and why (binding); it reaches it when final_error <= goal_tolerance.
    """

    SCHEMA = "glovebox.Plan"
    SHAPES = {"start_q": ("n",), "start_gamma": ("k",), "goal": (2,), "closest": (2,)}
    MAX_BYTES = 1 << 20
    DIMS = {"n": "joint_names", "k": "contact_names"}
    plan_id: Name
    goal_id: Count
    stamp_ns: Stamp
    feasible: bool
    reason: Text  # why not feasible, in words; "" when feasible
    joint_names: Annotated[list[Name], msgspec.Meta(min_length=1, max_length=MAX_JOINTS)]
    contact_names: Annotated[list[Name], msgspec.Meta(max_length=MAX_CONTACTS)]
    start_q: Array  # (n,) rad, the measured configuration planned from: where the approved path starts
    start_gamma: Array  # (k,) N, the support measured then
    segment_s: Annotated[float, msgspec.Meta(gt=0.0, le=60.0)]  # execution time per waypoint segment
    rate_hz: Annotated[float, msgspec.Meta(gt=0.0, le=MAX_RATE_HZ)]  # the stream's: command seq is due seq / rate_hz s in
    waypoints: Annotated[list[PlanWaypoint], msgspec.Meta(max_length=MAX_WAYPOINTS)]
    goal: Array  # (2,) m, the supervisor's target for the bar's centre
    goal_tolerance: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)]  # m: within it, the goal is reached
    final_error: Annotated[float, msgspec.Meta(ge=0.0)]  # m, from where the bar ends to the goal
    closest: Array  # (2,) m, where the bar's centre ends
    binding: Annotated[list[Text], msgspec.Meta(max_length=8)]  # what holds it back, in words, when it ends short
    plan_ms: Annotated[float, msgspec.Meta(ge=0.0)] = 0.0
    #: SHA-256 of the question the plan answers (planner.planning.question): the same question, the same
    #: waypoints. The planner's word, for records and replays: the bridge re-derives nothing from it
    question: Annotated[str, msgspec.Meta(pattern="^([0-9a-f]{64})?$")] = ""


class ApproveRequest(Message):
    """query on `approve` (the bridge's queryable): approve exactly this content."""

    SCHEMA = "glovebox.ApproveRequest"
    MAX_BYTES = 1 << 10
    plan_id: Name
    digest: Digest  # of the plan's bytes as the supervisor was shown them
    who: Name = ""


class ApproveReply(Message):
    """The bridge's answer to an ApproveRequest."""

    SCHEMA = "glovebox.ApproveReply"
    plan_id: Name
    accepted: bool
    reason: Text


class Approval(Message):
    """key `approved`: the bridge's every approval decision, for the record; the planner
    streams a plan when its approval is `accepted` and the digest is its own plan's."""

    SCHEMA = "glovebox.Approval"
    plan_id: Name
    digest: Annotated[str, msgspec.Meta(max_length=64)]  # "" when the request could not be read
    who: Name  # who asked: for the GUI, "app:<browser>", the browser holding control
    stamp_ns: Stamp
    accepted: bool
    reason: Text


class Abort(Message):
    """key `abort`: stop now. The bridge holds and latches until a Reset."""

    SCHEMA = "glovebox.Abort"
    stamp_ns: Stamp
    who: Name = ""
    reason: Text = ""


class Reset(Message):
    """key `reset`: clear a latched abort or fault."""

    SCHEMA = "glovebox.Reset"
    MAX_BYTES = 1 << 10
    stamp_ns: Stamp
    who: Name = ""


class Command(Message):
    """key `cmd`: one tick of the approved plan's stream."""

    SCHEMA = "glovebox.Command"
    SHAPES = {"q_des": ("n",), "tau_ff": ("n",)}
    MAX_BYTES = 2 << 10
    seq: Count  # from 0, one per period of the plan's rate_hz
    stamp_ns: Stamp  # the sender's clock
    plan_id: Name
    q_des: Array  # (n,) rad
    tau_ff: Array  # (n,) N·m, Eq. 10
    #: position along the path [start_q, waypoint 0, …], 0 at start_q, k at waypoint k−1: the plan's at seq / rate_hz
    phase: Phase
    final: bool = False


class State(Message):
    """key `state`: what the bridge measures and decides."""

    SCHEMA = "glovebox.State"
    MAX_BYTES = 64 << 10
    SHAPES = {
        "q": ("n",),
        "tau": ("n",),
        "contact_forces": ("k", 3),
        "contact_points": ("k", 3),
        "gamma": ("k",),
        "zmp": (2,),
        "fzmp": (2,),
        "object": (3,),
        "hands": (2, 3),
    }
    seq: Count
    stamp_ns: Stamp
    mode: Mode
    mode_since_ns: Stamp  # when the bridge entered this mode, on its wall clock
    plan_id: Name  # the approved plan, "" when none
    q: Array  # (n,) rad
    tau: Array  # (n,) N·m, applied after clamping
    contact_forces: Array  # (k, 3) N, force on the robot at each candidate
    contact_points: Array  # (k, 3) m
    gamma: Array  # (k,) N
    zmp: Array  # (2,) m
    fzmp: Array  # (2,) m
    zmp_distance: float  # m, |ZMP - centre|
    object: Array  # (3,) m
    hands: Array  # (2, 3) m
    phase: Phase
    fault: Text  # the last fault in words, "" when none
    clamped: Annotated[list[Name], msgspec.Meta(max_length=MAX_JOINTS)]  # joints clamped on the last command
    accepted: Count  # commands accepted since start
    rejected: Count  # commands rejected since start
    last_reject: Text
    #: every refusal since start (commands, plans, approvals, resets), by the rule that refused it
    refusals: Annotated[dict[Name, Count], msgspec.Meta(max_length=64)] = {}
    #: rad, the angle between the base's z axis now and at the start (0 where the base cannot move);
    #: a default, so recordings from before it decode
    tilt: Angle = 0.0
    #: the stream went quiet and the bridge follows the verified plan alone (bridge.safety's ride-through)
    riding: bool = False
    #: ms, the ride-through in progress, or the last one's length
    ridden_ms: Annotated[float, msgspec.Meta(ge=0.0, le=1e7)] = 0.0
    rides: Count = 0  # ride-throughs since start


class ReachMap(Message):
    """key `reach`: where the bar can be put from `start_q`, cell by cell (planner.planning.reach)."""

    SCHEMA = "glovebox.ReachMap"
    SHAPES = {"start_q": ("n",), "xs": ("nx",), "ys": ("ny",), "verdict": ("nx", "ny"), "error": ("nx", "ny")}
    MAX_BYTES = 128 << 10
    map_id: Count
    stamp_ns: Stamp
    start_q: Array  # (n,) rad, the configuration it was built from
    xs: Array  # (nx,) m, the cells' centres along x
    ys: Array  # (ny,) m, along y
    verdict: Array  # (nx, ny): 0 reached within goal_tolerance, 1 short but within r_o, 2 no safe plan
    error: Array  # (nx, ny) m, the bar's closest approach to each centre; +inf where no safe plan was found
    goal_tolerance: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)]
    seconds: Annotated[float, msgspec.Meta(ge=0.0)]  # its build, in solving time


class Status(Message):
    """key `status`: a process's state and its last event, in words."""

    SCHEMA = "glovebox.Status"
    MAX_BYTES = 16 << 10
    process: Name
    stamp_ns: Stamp
    state: Name
    text: Text
    #: what the process counts (the recorder: written, dropped)
    counters: Annotated[dict[Name, Count], msgspec.Meta(max_length=16)] = {}


MESSAGES: tuple[type[Message], ...] = (
    Goal,
    Plan,
    ApproveRequest,
    ApproveReply,
    Approval,
    Abort,
    Reset,
    Command,
    State,
    Status,
    ReachMap,
)


class _Header(msgspec.Struct):
    version: int = -1


_ENCODER = msgspec.msgpack.Encoder()
_HEADER = msgspec.msgpack.Decoder(_Header)
_DECODERS = {cls: msgspec.msgpack.Decoder(cls) for cls in MESSAGES}


def encode(msg: Message) -> bytes:
    return _ENCODER.encode(msg)


def decode(cls: type[Message], payload: bytes) -> Message:
    """Decode payload as cls, every array checked against its shape; WireError naming what is wrong otherwise."""
    name = cls.SCHEMA
    try:
        version = _HEADER.decode(payload).version
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise WireError(f"{name}: not a msgpack message ({exc})") from None
    if version != VERSION:
        raise WireError(f"{name}: schema version {version}, but this build speaks version {VERSION}")
    try:
        msg = _DECODERS[cls].decode(payload)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise WireError(f"{name}: {exc}") from None
    dims = {d: len(getattr(msg, field)) for d, field in cls.DIMS.items()}
    _check_shapes(msg, name, dims)
    for w in getattr(msg, "waypoints", ()):
        _check_shapes(w, f"{name}.waypoints[{w.index}]", dims)
    return msg


def _check_shapes(msg, where: str, dims: dict[str, int]) -> None:
    """Every array of msg against its declared shape; a dimension first seen in an array is bound by it.

    A shape's numbers and its dimensions already bound give the size it must have; one
    dimension not yet bound is bound by the array itself (the fields are checked in
    the order SHAPES lists them).
    """
    for field, shape in type(msg).SHAPES.items():
        size = len(getattr(msg, field))
        if size % 8:
            raise WireError(f"{where}.{field}: {size} bytes, not a whole number of float64")
        count = size // 8
        known = math.prod(d if isinstance(d, int) else dims[d] for d in shape if isinstance(d, int) or d in dims)
        unbound = [d for d in shape if isinstance(d, str) and d not in dims]
        if len(unbound) > 1:
            raise WireError(f"{where}.{field}: its shape {shape} has more than one dimension not yet known")
        if unbound and count % known == 0:
            dims[unbound[0]] = count // known
        elif count != known:
            raise WireError(f"{where}.{field}: {count} float64, expected {known} for shape {shape} with {dims}")


def digest(payload: bytes) -> str:
    """The SHA-256 of a message's bytes, in hex: what identifies a plan's content."""
    return hashlib.sha256(payload).hexdigest()


def clip(text: str, limit: int = MAX_TEXT) -> str:
    """text cut to fit a bounded field, with an ellipsis when cut: a sender's own strings always decode."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


def pack(a) -> bytes:
    """An array as little-endian float64 bytes, row-major."""
    return np.ascontiguousarray(a, dtype="<f8").tobytes()


def unpack(b: bytes, shape: int | tuple[int, ...], field: str = "array", finite: bool = True) -> np.ndarray:
    """The array packed in b, checked for its shape and (by default) finiteness."""
    shape = (shape,) if isinstance(shape, int) else shape
    size = math.prod(shape)
    if len(b) != 8 * size:
        raise WireError(f"{field}: {len(b)} bytes, expected {8 * size} for {size} float64 of shape {shape}")
    a = np.frombuffer(b, dtype="<f8").reshape(shape)
    if finite and not np.all(np.isfinite(a)):
        raise WireError(f"{field}: contains NaN or infinity")
    return a
