"""Every message that crosses Zenoh.

This is the wire contract between app, planner, bridge and recorder; the physics
never imports it, and it imports no Zenoh (the keys are wire.keys, the encodings
and sessions wire.session).

- Each message is a msgspec Struct encoded as msgpack, so any msgpack library
  (C++, JS, Rust) can read it.
- Each carries `version`. A receiver reads the version first and refuses any other
  with a message that names both, before looking at the fields.
- Arrays travel as little-endian float64 bytes (`pack` / `unpack`), with their
  shape stated beside each field.
- The Zenoh encoding names the schema: `application/msgpack;glovebox.Command/1`.
- Times are `time.time_ns()`: wall clock, so that processes on different machines
  compare stamps (keep their clocks synchronised, e.g. by PTP, when deployed).
"""

from __future__ import annotations

import enum
import math
from typing import ClassVar

import msgspec
import numpy as np

from wire.errors import WireError

VERSION = 1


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


class Goal(Message):
    """key `goal`: the supervisor's target for the bar's centre."""

    SCHEMA = "glovebox.Goal"
    goal_id: int
    stamp_ns: int
    target: bytes  # (2,) x, y in m, world frame
    who: str = ""


class PlanWaypoint(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    index: int
    status: str  # "solved" | "failed"
    reason: str
    q: bytes  # (n,) rad
    tau: bytes  # (n,) N·m, Eq. 10
    gamma: bytes  # (k,) N, one per contact candidate
    contact_points: bytes  # (k, 3) m, where each candidate's force acts on the link
    contact_forces: bytes  # (k, 3) N, force on the robot
    zmp: bytes  # (2,) m
    fzmp: bytes  # (2,) m
    object: bytes  # (3,) m, the bar's centre
    object_desired: bytes  # (2,) m
    hands: bytes  # (2, 3) m, where each palm holds the bar


class Plan(Message):
    """key `plan`: a preview. Only a feasible plan may be approved."""

    SCHEMA = "glovebox.Plan"
    plan_id: str
    goal_id: int
    stamp_ns: int
    feasible: bool
    reason: str  # why not feasible, in words; "" when feasible
    joint_names: list[str]
    contact_names: list[str]
    start_q: bytes  # (n,) the measured configuration planned from: where the approved path starts
    segment_s: float  # execution time per waypoint segment
    waypoints: list[PlanWaypoint]
    plan_ms: float = 0.0


class ApproveRequest(Message):
    """query on `approve` (the bridge's queryable)."""

    SCHEMA = "glovebox.ApproveRequest"
    plan_id: str
    who: str = ""


class ApproveReply(Message):
    """The bridge's answer to an ApproveRequest."""

    SCHEMA = "glovebox.ApproveReply"
    plan_id: str
    accepted: bool
    reason: str


class Approval(Message):
    """key `approved`: the bridge's every approval decision, for the record; the planner
    streams a plan when its approval is `accepted`."""

    SCHEMA = "glovebox.Approval"
    plan_id: str
    who: str  # who asked: for the GUI, "app:<browser>", the browser holding control
    stamp_ns: int
    accepted: bool
    reason: str


class Abort(Message):
    """key `abort`: stop now. The bridge holds and latches until a Reset."""

    SCHEMA = "glovebox.Abort"
    stamp_ns: int
    who: str = ""
    reason: str = ""


class Reset(Message):
    """key `reset`: clear a latched abort or fault."""

    SCHEMA = "glovebox.Reset"
    stamp_ns: int
    who: str = ""


class Command(Message):
    """key `cmd`: one tick of the approved plan's stream."""

    SCHEMA = "glovebox.Command"
    seq: int  # strictly increasing within a plan
    stamp_ns: int
    plan_id: str
    q_des: bytes  # (n,) rad
    tau_ff: bytes  # (n,) N·m
    phase: float  # position along the path [start_q, waypoint 0, …]: 0 at start_q, k at waypoint k−1
    final: bool = False


class State(Message):
    """key `state`: what the bridge measures and decides."""

    SCHEMA = "glovebox.State"
    seq: int
    stamp_ns: int
    mode: Mode
    mode_since_ns: int  # when the bridge entered this mode
    plan_id: str  # the approved plan, "" when none
    q: bytes  # (n,) rad
    tau: bytes  # (n,) N·m, applied after clamping
    contact_forces: bytes  # (k, 3) N, force on the robot at each candidate
    contact_points: bytes  # (k, 3) m
    gamma: bytes  # (k,) N
    zmp: bytes  # (2,) m
    fzmp: bytes  # (2,) m
    zmp_distance: float  # m, |ZMP - centre|
    object: bytes  # (3,) m
    hands: bytes  # (2, 3) m
    phase: float
    fault: str  # the last fault in words, "" when none
    clamped: list[str]  # joints whose torque was clamped on the last command
    accepted: int  # commands accepted since start
    rejected: int  # commands rejected since start
    last_reject: str


class Status(Message):
    """key `status`: a process's state and its last event, in words."""

    SCHEMA = "glovebox.Status"
    process: str
    stamp_ns: int
    state: str
    text: str


MESSAGES: tuple[type[Message], ...] = (Goal, Plan, ApproveRequest, ApproveReply, Approval, Abort, Reset, Command, State, Status)


class _Header(msgspec.Struct):
    version: int = -1


_ENCODER = msgspec.msgpack.Encoder()
_HEADER = msgspec.msgpack.Decoder(_Header)
_DECODERS = {cls: msgspec.msgpack.Decoder(cls) for cls in MESSAGES}


def encode(msg: Message) -> bytes:
    return _ENCODER.encode(msg)


def decode(cls: type[Message], payload: bytes) -> Message:
    """Decode payload as cls; WireError naming what is wrong otherwise."""
    name = cls.SCHEMA
    try:
        version = _HEADER.decode(payload).version
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise WireError(f"{name}: not a msgpack message ({exc})") from None
    if version != VERSION:
        raise WireError(f"{name}: schema version {version}, but this build speaks version {VERSION}")
    try:
        return _DECODERS[cls].decode(payload)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise WireError(f"{name}: {exc}") from None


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
