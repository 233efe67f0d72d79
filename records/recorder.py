"""`glovebox record`: every message under the prefix into an MCAP file under recordings/.

The Zenoh callbacks only queue (key, payload, time), into a bounded queue: past
MAX_QUEUE entries or MAX_QUEUE_BYTES, a message is dropped and counted, never
waited for. The writer thread decodes, writes and, at least every flush_s (0.5 s),
even with a backlog, closes the chunk and fsyncs it, so a crash of any process,
the recorder included, loses at most that.

A write that fails (a full disk, any OSError) raises an alarm on `status` (state
ALARM) and stops the writing: the file keeps what was flushed, and the recorder
keeps running, counting what it cannot keep, so the rest of the stack goes on.
Its `status` carries its counters (written, dropped, errors) every second.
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
from wire.log import Log, survives
from wire.realtime import prompt_callbacks
from wire.session import encoding, open_session

#: compressed chunks are closed at this size, or by the flush timer, whichever comes first
CHUNK_BYTES = 1 << 20
#: the queue between Zenoh's callbacks and the writer: at 1 kHz of commands and 100 Hz of
#: states that is over a minute of backlog, and at most this much memory
MAX_QUEUE = 100_000
MAX_QUEUE_BYTES = 256 << 20
#: bytes of a payload kept when it is bigger than any message: the start of what came
MAX_RECORD = 64 << 10
#: s between two statuses with the counters
STATUS_S = 1.0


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
        self.queued_bytes = 0
        self.last_fault = ""
        self.written = 0
        self.dropped = 0  # not queued: the queue was full
        self.errors = 0  # queued, but could not be written
        self.alarm = ""  # the write error that stopped the writing, "" while it goes on
        self.log = Log("record")
        self.status_pub = None
        self.path: Path | None = None

    # -- Zenoh's callbacks: queue and return, whatever arrives -----------------------
    def _queue(self, entry: tuple, size: int) -> None:
        if len(self.queue) >= MAX_QUEUE or self.queued_bytes + size > MAX_QUEUE_BYTES:
            self.dropped += 1
            return
        self.queued_bytes += size
        self.queue.append(entry)

    @survives
    def on_sample(self, sample: zenoh.Sample) -> None:
        size = len(sample.payload)
        if size > MAX_RECORD:  # no message of ours: its start is kept, with its size, not all of it
            payload = sample.payload.to_bytes()[:MAX_RECORD]  # the transport bounds it at MAX_MESSAGE
        else:
            payload = sample.payload.to_bytes()
        self._queue(("sample", str(sample.key_expr), payload, time.time_ns(), size), len(payload))

    @survives
    def on_alive(self, sample: zenoh.Sample) -> None:
        self._queue(("alive", str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT, time.time_ns(), 0), 0)

    # -- the writer ----------------------------------------------------------------
    def _entry(self, log: McapLog, kind: str, key: str, data, t: int, size: int) -> None:
        if kind == "alive":
            log.write("alive", recording.Alive(process=key.rsplit("/", 1)[-1], alive=data), t)
            return
        topic = key[len(self.keys.prefix) + 1 :]
        cls = recording.TOPICS.get(topic)
        if cls is None:
            log.write("undecodable", recording.undecodable(key, f"no message is defined for key {topic!r}", data), t)
            return
        if size > cls.MAX_BYTES:
            why = f"{size} bytes, more than the {cls.MAX_BYTES} the largest legal {cls.SCHEMA} takes (its first {len(data)} kept)"
            log.write("undecodable", recording.undecodable(key, why, data), t)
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

    def write(self, log: McapLog, stop: threading.Event) -> None:
        """The writer's loop, until stop: drain, fsync every flush_s whatever the backlog, say the counters."""
        next_flush = next_status = time.monotonic() + self.cfg.flush_s
        while not stop.is_set():
            self._drain(log, deadline=next_flush)
            now = time.monotonic()
            if now >= next_flush:
                self._flush(log)
                next_flush = now + self.cfg.flush_s
            if now >= next_status:
                self._status()
                next_status = now + STATUS_S
            if not self.queue:
                time.sleep(0.005)

    def _drain(self, log: McapLog, deadline: float | None = None) -> None:
        """Write what is queued, and stop at the flush deadline (monotonic s), backlog or not."""
        n = 0
        while self.queue:
            entry = self.queue.popleft()
            self.queued_bytes -= len(entry[2]) if entry[0] == "sample" else 0
            if self.alarm:
                self.errors += 1
                continue
            try:
                self._entry(log, *entry)
                self.written += 1
            except OSError as exc:
                self._failed(exc)
            except Exception as exc:  # a message the JSON record cannot hold: counted, and the next one goes on
                self.errors += 1
                self.log(f"could not record a message on {entry[1]}: {type(exc).__name__}: {exc}")
            n += 1
            if deadline is not None and n % 256 == 0 and time.monotonic() >= deadline:
                return

    def _flush(self, log: McapLog) -> None:
        if self.alarm:
            return
        try:
            log.flush()
        except OSError as exc:
            self._failed(exc)

    def _failed(self, exc: OSError) -> None:
        self.alarm = f"cannot write the recording: {exc}; kept what was flushed before, recording stopped"
        self.errors += 1
        self.log(self.alarm)
        self._status()

    def _status(self) -> None:
        state, text = ("ALARM", self.alarm) if self.alarm else ("RECORDING", f"writing {self.path}")
        counters = {"written": self.written, "dropped": self.dropped, "errors": self.errors, "queued": len(self.queue)}
        msg = schema.Status(process="recorder", stamp_ns=time.time_ns(), state=state, text=schema.clip(text), counters=counters)
        if self.status_pub is None:
            return
        try:
            self.status_pub.put(schema.encode(msg))
        except Exception as exc:  # the bus going away at shutdown: the file is what matters
            self.log(f"status: {exc}")

    def run(self, stop: threading.Event, ready: threading.Event | None = None) -> Path:
        self.cfg.out.mkdir(parents=True, exist_ok=True)
        self.path = path = self.cfg.out / f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.mcap"
        meta = {"prefix": self.cfg.prefix, "host": socket.gethostname(), "started_ns": str(time.time_ns())}
        log = McapLog(path, meta, load_scene(self.cfg.scene).path)  # a bad scene is an error before the file
        print(f"record: writing {path}", flush=True)
        prompt_callbacks()  # the Zenoh callbacks must keep up, or the router waits on this link
        try:
            with ExitStack() as owned:
                session = owned.enter_context(open_session(self.cfg.endpoints))
                self.status_pub = owned.enter_context(
                    session.declare_publisher(self.keys.status, encoding=encoding(schema.Status))
                )
                owned.callback(self._drain, log)  # on the way out, once the subscribers are gone: all they queued
                declare = owned.enter_context
                declare(session.declare_subscriber(self.keys.everything, self.on_sample))
                declare(session.liveliness().declare_subscriber(self.keys.alive_all, self.on_alive, history=True))
                declare(session.liveliness().declare_token(self.keys.alive("recorder")))
                if ready is not None:
                    ready.set()
                self.write(log, stop)
        finally:
            try:
                log.close() if not self.alarm else log.file.close()
            except OSError as exc:
                self.log(f"could not finish {path}: {exc}; it reads up to its last flushed chunk")
            print(f"record: {self.written} messages in {path}", file=sys.stderr, flush=True)
        return path
