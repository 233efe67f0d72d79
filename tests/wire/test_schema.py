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
    payload = msgspec.msgpack.encode({"version": 2, "anything": 1})
    with pytest.raises(WireError, match="schema version 2, but this build speaks version 1"):
        schema.decode(schema.Command, payload)


def test_garbage_and_missing_fields_are_wire_errors():
    with pytest.raises(WireError, match="not a msgpack message"):
        schema.decode(schema.Command, b"\xc1\xff garbage")
    with pytest.raises(WireError, match="missing required field"):
        schema.decode(schema.Command, msgspec.msgpack.encode({"version": 1, "seq": 1}))
    with pytest.raises(WireError, match="Expected `int`"):
        schema.decode(schema.Command, schema.encode(_cmd()).replace(b"\xa3seq\x03", b"\xa3seq\xa1x"))


def test_unpack_checks_size_and_finiteness():
    with pytest.raises(WireError, match="q_des: 16 bytes, expected 64"):
        schema.unpack(schema.pack([1.0, 2.0]), 8, "q_des")
    with pytest.raises(WireError, match="q_des: contains NaN"):
        schema.unpack(schema.pack([np.nan, 2.0]), 2, "q_des")
    assert np.isnan(schema.unpack(schema.pack([np.nan]), 1, finite=False)[0])


def test_keys_live_under_the_prefix():
    k = Keys("site3/valkyrie/")
    assert k.cmd == "site3/valkyrie/cmd" and k.alive("bridge") == "site3/valkyrie/alive/bridge"
    with pytest.raises(WireError, match="plain key expression"):
        Keys("glovebox/*")
