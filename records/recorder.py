"""`glovebox record`: every message under the prefix into an MCAP file under recordings/.

The Zenoh callbacks only queue (key, payload, time); the writer thread decodes,
writes and, at least every flush_s (0.5 s), closes the chunk and flushes it to the disk,
so a crash of any process, the recorder included, loses at most that last second.
"""

from __future__ import annotations

import collections
import os
import socket
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import msgspec
import zenoh
from mcap.writer import CompressionType, Writer

from planner.scene import load_scene
from records import recording
from records.config import RecordConfig
from wire import schema
from wire.errors import WireError
from wire.keys import Keys
from wire.realtime import prompt_callbacks
from wire.session import open_session

#: compressed chunks are closed at this size, or by the flush timer, whichever comes first
CHUNK_BYTES = 1 << 20


class McapLog:
    """The MCAP file: one JSON channel per topic, each with its JSON schema."""

    def __init__(self, path: Path, metadata: dict[str, str], scene: Path):
        self.file = open(path, "wb")
        self.writer = Writer(self.file, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        self.writer.start(profile="", library="glovebox record")
        self.writer.add_metadata("session", {**metadata, "scene": str(scene)})
        now = time.time_ns()
        self.writer.add_attachment(now, now, recording.SCENE_ATTACHMENT, "application/toml", scene.read_bytes())
        self.channels = {}
        for topic, cls in (recording.TOPICS | recording.EXTRA).items():
            sid = self.writer.register_schema(
                name=getattr(cls, "SCHEMA", "") or f"glovebox.{cls.__name__}",
                encoding="jsonschema",
                data=msgspec.json.encode(recording.json_schema(cls)),
            )
            self.channels[topic] = self.writer.register_channel(topic=f"/{topic}", message_encoding="json", schema_id=sid)

    def write(self, topic: str, msg, log_ns: int) -> None:
        publish = getattr(msg, "stamp_ns", log_ns) or log_ns
        self.writer.add_message(self.channels[topic], log_time=log_ns, data=recording.encode(msg), publish_time=publish)

    def flush(self) -> None:
        self.writer.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        self.writer.finish()
        self.file.close()


class Recorder:
    def __init__(self, cfg: RecordConfig = RecordConfig()):
        self.cfg = cfg
        self.keys = Keys(cfg.prefix)
        self.queue: collections.deque = collections.deque()
        self.last_fault = ""
        self.written = 0

    def on_sample(self, sample: zenoh.Sample) -> None:
        self.queue.append(("sample", str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))

    def on_alive(self, sample: zenoh.Sample) -> None:
        self.queue.append(("alive", str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT, time.time_ns()))

    def _entry(self, log: McapLog, kind: str, key: str, data, t: int) -> None:
        if kind == "alive":
            log.write("alive", recording.Alive(process=key.rsplit("/", 1)[-1], alive=data), t)
            return
        topic = key[len(self.keys.prefix) + 1 :]
        cls = recording.TOPICS.get(topic)
        if cls is None:
            log.write("undecodable", recording.undecodable(key, f"no message is defined for key {topic!r}", data), t)
            return
        try:
            msg = schema.decode(cls, data)
        except WireError as exc:
            log.write("undecodable", recording.undecodable(key, str(exc), data), t)
            return
        log.write(topic, msg, t)
        if topic == "state" and msg.fault != self.last_fault:
            self.last_fault = msg.fault
            if msg.fault:
                log.write("faults", recording.Fault(mode=msg.mode, fault=msg.fault, stamp_ns=msg.stamp_ns), t)

    def run(self, stop: threading.Event, ready: threading.Event | None = None) -> Path:
        self.cfg.out.mkdir(parents=True, exist_ok=True)
        path = self.cfg.out / f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.mcap"
        meta = {"prefix": self.cfg.prefix, "host": socket.gethostname(), "started_ns": str(time.time_ns())}
        log = McapLog(path, meta, load_scene(self.cfg.scene).path)  # a bad scene is an error before the file
        print(f"record: writing {path}", flush=True)
        prompt_callbacks()  # the Zenoh callbacks must keep up, or the router waits on this link
        try:
            with ExitStack() as owned:
                session = owned.enter_context(open_session(self.cfg.endpoints))
                owned.callback(self._drain, log)  # on the way out, once the subscribers are gone: all they queued
                declare = owned.enter_context
                declare(session.declare_subscriber(self.keys.everything, self.on_sample))
                declare(session.liveliness().declare_subscriber(self.keys.alive_all, self.on_alive, history=True))
                declare(session.liveliness().declare_token(self.keys.alive("recorder")))
                if ready is not None:
                    ready.set()
                next_flush = time.monotonic() + self.cfg.flush_s
                while not stop.is_set():
                    self._drain(log)
                    if time.monotonic() >= next_flush:
                        log.flush()
                        next_flush = time.monotonic() + self.cfg.flush_s
                    time.sleep(0.005)
        finally:
            log.close()
            print(f"record: {self.written} messages in {path}", file=sys.stderr, flush=True)
        return path

    def _drain(self, log: McapLog) -> None:
        while self.queue:
            self._entry(log, *self.queue.popleft())
            self.written += 1
