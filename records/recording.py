"""Session recordings: every message under the prefix, in an MCAP file that Foxglove opens.

One channel per key (`/goal`, `/plan`, `/approved`, `/abort`, `/reset`, `/cmd`,
`/state`, `/status`, `/reach`), plus `/alive` (liveliness changes), `/faults` (each new fault
the bridge reports) and `/undecodable` (payloads that were not a message, kept as
they came). Messages are JSON with a JSON schema, so Foxglove can plot any field:
the wire's float64 byte arrays become flat lists of numbers (`zmp[1]`,
`contact_forces[3]`). `decode` turns a record back into the wire's Struct.

The scene the session ran (its TOML file, as it was) is attached as `scene.toml`, so
a replay or a report draws and checks against the glovebox that was, not the one on
disk today.
"""

from __future__ import annotations

import base64
import functools
import tomllib
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np
from mcap.reader import make_reader
from mcap.records import Attachment
from mcap.stream_reader import StreamReader

from planner.errors import SceneError
from planner.scene import Scene, load_scene, parse_scene
from wire import schema
from wire.keys import MESSAGES

#: the attachment holding the session's scene file
SCENE_ATTACHMENT = "scene.toml"

#: MCAP topic of each wire message, by the key it travels on (approve is a query: its replies are `approved`)
TOPICS: dict[str, type[schema.Message]] = {k: cls for k, cls in MESSAGES.items() if k != "approve"}


class Alive(msgspec.Struct):
    """/alive: a process's liveliness token appeared (alive) or went (lost)."""

    process: str
    alive: bool


class Fault(msgspec.Struct):
    """/faults: the bridge reported a new fault."""

    mode: str
    fault: str
    stamp_ns: int


class Undecodable(msgspec.Struct):
    """/undecodable: a payload on `key` that was not its message, as it came."""

    key: str
    error: str
    payload_base64: str


EXTRA = {"alive": Alive, "faults": Fault, "undecodable": Undecodable}


@functools.cache
def _layout(cls) -> tuple[tuple[str, str, type | None], ...]:
    """(name, kind, element Struct) of each field: "array" (float64 bytes), "structs" or "plain".

    Cached: msgspec.structs.fields evaluates the annotations afresh on every call, and
    that was 95% of the recorder's time per message (0.14 ms, at 1.1 k messages/s).
    """
    hints = typing.get_type_hints(cls)  # without the fields' Annotated bounds
    out = []
    for f in msgspec.structs.fields(cls):
        args = typing.get_args(hints[f.name])
        if hints[f.name] is bytes:
            out.append((f.name, "array", None))
        elif args and isinstance(args[0], type) and issubclass(args[0], msgspec.Struct):
            out.append((f.name, "structs", args[0]))
        else:
            out.append((f.name, "plain", None))
    return tuple(out)


def to_json(msg) -> dict:
    """A Struct as JSON-able builtins, its byte arrays as lists of numbers."""
    out = {}
    for name, kind, _ in _layout(type(msg)):
        v = getattr(msg, name)
        if kind == "array":
            v = np.frombuffer(v, dtype="<f8").tolist()
        elif kind == "structs":
            v = [to_json(x) for x in v]
        out[name] = v
    return out


def from_json(cls, data: dict):
    """The inverse of to_json."""
    kw = {}
    for name, kind, element in _layout(cls):
        if name not in data:
            continue
        v = data[name]
        if kind == "array":
            v = schema.pack(np.array([np.nan if x is None else x for x in v], dtype=float))
        elif kind == "structs":
            v = [from_json(element, x) for x in v]
        kw[name] = v
    return cls(**kw)


def json_schema(cls) -> dict:
    """cls's JSON schema, with the byte arrays as arrays of numbers (null for NaN)."""

    def walk(node):
        if isinstance(node, dict):
            if node.get("contentEncoding") == "base64":
                return {"type": "array", "items": {"type": ["number", "null"]}}
            return {k: walk(v) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    return walk(msgspec.json.schema(cls))


_JSON = msgspec.json.Encoder()


def encode(msg) -> bytes:
    return _JSON.encode(to_json(msg))


def undecodable(key: str, error: str, payload: bytes) -> Undecodable:
    return Undecodable(key=key, error=error, payload_base64=base64.b64encode(payload).decode())


@dataclass(frozen=True)
class Record:
    topic: str  # without the slash
    log_ns: int  # when the recorder received it
    message: object  # the wire Struct (or Alive / Fault / Undecodable)


class RecordingError(Exception):
    """A recording that cannot be read, or says too little for what was asked."""


def scene_of(path: str | Path, override: str | None = None) -> Scene:
    """The scene a recording was made with, or the scene `override` names.

    Eq.-level checks (the report's, the replay's drawing) need the glovebox that was:
    a recording without the attachment (recorded before it was written) needs the
    override, never a silent guess.
    """
    if override is not None:
        return load_scene(override)
    found = None
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Attachment) and rec.name == SCENE_ATTACHMENT:
                    found = rec
                    break
        except Exception:  # a cut file: the attachment, written first, is before the cut
            pass
    if found is None:
        raise RecordingError(f"{path}: the recording carries no {SCENE_ATTACHMENT}; name its scene with --scene")
    try:
        data = tomllib.loads(found.data.decode())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SceneError(f"{path}: its {SCENE_ATTACHMENT} is not valid TOML: {exc}") from None
    return parse_scene(data, Path(Path(path).name) / SCENE_ATTACHMENT)  # named as inside the recording


def read(path: str | Path) -> Iterator[Record]:
    """Every record in order. A file cut short (the recorder killed) reads up to its last whole chunk."""
    classes = TOPICS | EXTRA
    with open(path, "rb") as f:
        reader = make_reader(f)
        try:
            finished = reader.get_summary() is not None
        except Exception:  # no footer: the recorder did not finish the file
            finished = False
        if finished:
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                topic = channel.topic.lstrip("/")
                yield Record(topic, message.log_time, from_json(classes[topic], msgspec.json.decode(message.data)))
            return
    yield from _read_unfinished(path, classes)


def _read_unfinished(path, classes) -> Iterator[Record]:
    from mcap.records import Channel, Message

    channels: dict[int, str] = {}
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic.lstrip("/")
                elif isinstance(rec, Message):
                    topic = channels[rec.channel_id]
                    yield Record(topic, rec.log_time, from_json(classes[topic], msgspec.json.decode(rec.data)))
        except Exception:
            return  # the cut: everything before it has been read
