import math

import msgspec
import numpy as np
import pytest

from wire import schema
from wire.errors import WireError
from wire.keys import Keys


def _cmd(**kw):
    fields = dict(seq=3, stamp_ns=10, plan_id="p", q_des=schema.pack(np.arange(8.0)), tau_ff=schema.pack(np.zeros(8)), phase=0.5)
    return schema.Command(**(fields | kw))


def test_round_trip_keeps_every_field():
    msg = _cmd(final=True)
    back = schema.decode(schema.Command, schema.encode(msg))
    assert back == msg
    np.testing.assert_array_equal(schema.unpack(back.q_des, 8), np.arange(8.0))


def test_arrays_are_little_endian_float64():
    assert schema.pack([1.0]) == np.array([1.0], dtype="<f8").tobytes()
    assert len(schema.pack(np.zeros((4, 3)))) == 96


def test_wrong_version_is_named_before_the_fields():
    payload = msgspec.msgpack.encode({"version": 1, "anything": 1})
    with pytest.raises(WireError, match="schema version 1, but this build speaks version 2"):
        schema.decode(schema.Command, payload)


def test_garbage_and_missing_fields_are_wire_errors():
    with pytest.raises(WireError, match="not a msgpack message"):
        schema.decode(schema.Command, b"\xc1\xff garbage")
    with pytest.raises(WireError, match="missing required field"):
        schema.decode(schema.Command, msgspec.msgpack.encode({"version": schema.VERSION, "seq": 1}))
    with pytest.raises(WireError, match="Expected `int`"):
        schema.decode(schema.Command, schema.encode(_cmd()).replace(b"\xa3seq\x03", b"\xa3seq\xa1x"))


def test_unpack_checks_size_and_finiteness():
    with pytest.raises(WireError, match="q_des: 16 bytes, expected 64"):
        schema.unpack(schema.pack([1.0, 2.0]), 8, "q_des")
    with pytest.raises(WireError, match="q_des: contains NaN"):
        schema.unpack(schema.pack([np.nan, 2.0]), 2, "q_des")
    assert np.isnan(schema.unpack(schema.pack([np.nan]), 1, finite=False)[0])


def _state(**kw) -> schema.State:
    z = schema.pack
    fields = dict(
        seq=0, stamp_ns=1, mode="IDLE", mode_since_ns=0, plan_id="", q=z(np.zeros(8)), tau=z(np.zeros(8)),
        contact_forces=z(np.zeros((4, 3))), contact_points=z(np.zeros((4, 3))), gamma=z(np.zeros(4)), zmp=z([0, 0]),
        fzmp=z([0, 0]), zmp_distance=0.0, object=z(np.zeros(3)), hands=z(np.zeros((2, 3))), phase=0.0, fault="",
        clamped=[], accepted=0, rejected=0, last_reject="",
    )  # fmt: skip
    return schema.State(**(fields | kw))


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(q=b"1234567"), "State.q: 7 bytes, not a whole number of float64"),
        (dict(tau=schema.pack(np.zeros(7))), "State.tau: 7 float64, expected 8"),
        (dict(hands=schema.pack(np.zeros(5))), "State.hands: 5 float64, expected 6"),
        (dict(contact_points=schema.pack(np.zeros((3, 3)))), "State.contact_points: 9 float64, expected 12"),
        (dict(mode="MOVING ON"), "Invalid enum value"),
        (dict(fault="x" * 1025), "length <= 1024"),
        (dict(plan_id="p" * 65), "length <= 64"),
        (dict(seq=-1), ">= 0"),
        (dict(phase=float("nan")), ">= 0.0"),
        (dict(tilt=float("nan")), ">= 0.0"),
        (dict(tilt=-0.1), ">= 0.0"),
        (dict(tilt=float("inf")), "<= 3.14"),
        (dict(clamped=["j"] * 33), "length <= 32"),
    ],
)
def test_every_array_has_its_declared_shape_and_every_string_its_bound(change, words):
    assert schema.decode(schema.State, schema.encode(_state())) == _state()
    with pytest.raises(WireError, match=words):
        schema.decode(schema.State, schema.encode(_state(**change)))


def test_the_tilt_round_trips_and_a_state_from_before_it_decodes_level():
    assert schema.decode(schema.State, schema.encode(_state(tilt=0.25))).tilt == 0.25
    old = msgspec.to_builtins(_state(), builtin_types=(bytes,))
    del old["tilt"]
    assert schema.decode(schema.State, msgspec.msgpack.encode(old)).tilt == 0.0


def test_a_plans_dimensions_are_its_joint_and_contact_names():
    from tests.app.messages import plan

    good = plan(1)
    assert schema.decode(schema.Plan, schema.encode(good)) == good
    bad = msgspec.structs.replace(good, joint_names=good.joint_names[:7])
    with pytest.raises(WireError, match=r"Plan.start_q: 8 float64, expected 7"):
        schema.decode(schema.Plan, schema.encode(bad))
    wp = msgspec.structs.replace(good.waypoints[2], gamma=schema.pack(np.zeros(3)))
    with pytest.raises(WireError, match=r"Plan.waypoints\[2\].gamma: 3 float64, expected 4"):
        schema.decode(schema.Plan, schema.encode(msgspec.structs.replace(good, waypoints=[*good.waypoints[:2], wp])))


def test_the_largest_legal_message_fits_zenohs_limit():
    from wire.session import MAX_MESSAGE

    n, k, text = schema.MAX_JOINTS, schema.MAX_CONTACTS, "\U0001f600" * schema.MAX_TEXT  # four bytes a character
    z = schema.pack
    wp = schema.PlanWaypoint(
        index=0, status="solved", phase="settle", reason=text, q=z(np.zeros(n)), tau=z(np.zeros(n)), gamma=z(np.zeros(k)),
        contact_points=z(np.zeros((k, 3))), contact_forces=z(np.zeros((k, 3))), zmp=z(np.zeros(2)), fzmp=z(np.zeros(2)),
        object=z(np.zeros(3)), object_desired=z(np.zeros(2)), hands=z(np.zeros((2, 3))),
    )  # fmt: skip
    names = ["n" * schema.MAX_NAME]
    big = schema.Plan(
        plan_id=names[0], goal_id=2**63 - 1, stamp_ns=2**63 - 1, feasible=True, reason=text, joint_names=names * n,
        contact_names=names * k, start_q=z(np.zeros(n)), start_gamma=z(np.zeros(k)), segment_s=1.0, rate_hz=1000.0,
        waypoints=[wp] * schema.MAX_WAYPOINTS, goal=z(np.zeros(2)), goal_tolerance=1.0, final_error=1e9, closest=z(np.zeros(2)),
        binding=[text] * 8,
    )  # fmt: skip
    payload = schema.encode(big)
    assert schema.decode(schema.Plan, payload) == big
    assert len(payload) <= MAX_MESSAGE, len(payload)


def test_a_digest_names_the_content():
    a, b = schema.encode(_cmd()), schema.encode(_cmd(seq=4))
    assert schema.digest(a) == schema.digest(bytes(a)) != schema.digest(b)
    assert len(schema.digest(a)) == 64 and schema.clip("x" * 2000).endswith("…") and len(schema.clip("x" * 2000)) == 1024


def test_keys_live_under_the_prefix():
    k = Keys("site3/valkyrie/")
    assert k.cmd == "site3/valkyrie/cmd" and k.alive("bridge") == "site3/valkyrie/alive/bridge"
    with pytest.raises(WireError, match="plain key expression"):
        Keys("glovebox/*")


def _largest() -> list[schema.Message]:
    """The largest legal message of each kind: every string, list and array at its bound."""
    n, k, big = schema.MAX_JOINTS, schema.MAX_CONTACTS, 2**63 - 1
    name, text, z = "\U0001f600" * schema.MAX_NAME, "\U0001f600" * schema.MAX_TEXT, schema.pack
    counts = {f"{i:02d}" + "\U0001f600" * (schema.MAX_NAME - 2): big for i in range(64)}
    return [
        schema.Goal(goal_id=big, stamp_ns=big, target=z(np.zeros(2)), who=name),
        schema.ApproveRequest(plan_id=name, digest="f" * 64, who=name),
        schema.ApproveReply(plan_id=name, accepted=True, reason=text),
        schema.Approval(plan_id=name, digest="f" * 64, who=name, stamp_ns=big, accepted=True, reason=text),
        schema.Abort(stamp_ns=big, who=name, reason=text),
        schema.Reset(stamp_ns=big, who=name),
        schema.Command(seq=big, stamp_ns=big, plan_id=name, q_des=z(np.zeros(n)), tau_ff=z(np.zeros(n)), phase=128.0),
        _state(
            seq=big, stamp_ns=big, mode_since_ns=big, plan_id=name, q=z(np.zeros(n)), tau=z(np.zeros(n)),
            contact_forces=z(np.zeros((k, 3))), contact_points=z(np.zeros((k, 3))), gamma=z(np.zeros(k)), fault=text,
            clamped=[name] * n, accepted=big, rejected=big, last_reject=text, refusals=counts, tilt=math.pi,
        ),
        schema.Status(process=name, stamp_ns=big, state=name, text=text, counters=dict(list(counts.items())[:16])),
        schema.ReachMap(
            map_id=big, stamp_ns=big, start_q=z(np.zeros(n)), xs=z(np.zeros(64)), ys=z(np.zeros(32)),
            verdict=z(np.zeros((64, 32))), error=z(np.zeros((64, 32))), goal_tolerance=1.0, seconds=1e9,
        ),
    ]  # fmt: skip


@pytest.mark.parametrize("msg", _largest(), ids=lambda m: type(m).__name__)
def test_the_largest_legal_message_of_each_kind_fits_its_bound(msg):
    payload = schema.encode(msg)
    assert schema.decode(type(msg), payload) == msg
    assert len(payload) <= type(msg).MAX_BYTES, (len(payload), type(msg).MAX_BYTES)
