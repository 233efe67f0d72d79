"""Rate limits for what a process says: a flood of bad input cannot flood its log or the bus.

Every process logs what it refuses; at 10 kHz of garbage that would be 10 k lines a
second, and a `status` message for each would pass the flood on to every subscriber.
"""

from __future__ import annotations

import sys
import threading
import time

#: no line is longer than this (characters): a refused payload's text is echoed only in part
LINE = 400


class Bucket:
    """A token bucket: bursts of `burst`, then `per_s` a second; counts what it holds back."""

    def __init__(self, per_s: float = 20.0, burst: int = 50):
        self.per_s, self.burst = per_s, burst
        self.tokens, self.last, self.dropped = float(burst), time.monotonic(), 0
        self.lock = threading.Lock()

    def take(self) -> int | None:
        """None when held back; else how many were held back since the last one let through."""
        with self.lock:
            now = time.monotonic()
            self.tokens = min(self.burst, self.tokens + (now - self.last) * self.per_s)
            self.last = now
            if self.tokens < 1.0:
                self.dropped += 1
                return None
            self.tokens -= 1.0
            dropped, self.dropped = self.dropped, 0
            return dropped


class Log:
    """A process's lines on stderr, through a Bucket; the dropped ones are counted in the next line."""

    def __init__(self, process: str, per_s: float = 20.0, burst: int = 50):
        self.process = process
        self.bucket = Bucket(per_s, burst)

    def __call__(self, text: str) -> None:
        dropped = self.bucket.take()
        if dropped is None:
            return
        extra = f" (+{dropped} lines dropped)" if dropped else ""
        line = text if len(text) <= LINE else text[: LINE - 1] + "…"
        print(f"{self.process}: {line}{extra}", file=sys.stderr, flush=True)


def survives(method):
    """A Zenoh callback method that never raises into Zenoh: whatever goes wrong goes to `self.log`.

    A payload nobody foresaw must not end a process, nor leave Zenoh's callback
    thread with an exception it only prints.
    """

    def callback(self, arg) -> None:
        try:
            method(self, arg)
        except Exception as exc:
            self.log(f"{method.__name__}: {type(exc).__name__}: {exc}")

    callback.__name__ = method.__name__
    callback.__doc__ = method.__doc__
    return callback
