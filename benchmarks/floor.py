"""The machine's floor for the command stream: bare Zenoh between two processes, no work.

    python -m benchmarks.floor [--seconds 60]

A publisher process puts a Command-sized message (the planner's encoding, its
session config and QoS) at 1 kHz, and a subscriber process (a router, like the
bridge) records each arrival; nothing else runs. Its p99 is what the runtime's
1 kHz p99 (benchmarks.runtime) can at best reach on this machine: side by side
with the same stream through planner and bridge under load.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

from benchmarks.markdown import write_section
from glovebox import schema
from glovebox.session import Endpoints, open_session, prompt_callbacks, realtime
from tests.stack import REPO, free_port

KEY = "floor/cmd"


def publish(router: str, seconds: float, rate: float) -> None:
    prompt_callbacks()
    realtime("floor publisher")
    with open_session(Endpoints("client", connect=(router,))) as s:
        pub = s.declare_publisher(
            KEY, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True
        )
        q = schema.pack(np.zeros(8))
        t0, dt = time.perf_counter(), 1.0 / rate
        for seq in range(int(seconds * rate)):
            msg = schema.Command(seq=seq, stamp_ns=time.time_ns(), plan_id="floor", q_des=q, tau_ff=q, phase=0.0)
            pub.put(schema.encode(msg))
            wait = t0 + (seq + 1) * dt - time.perf_counter()
            if wait > 0:
                time.sleep(wait)


def subscribe(router: str, out: Path, seconds: float) -> None:
    prompt_callbacks()
    realtime("floor subscriber")
    rows = []

    def on(sample):
        now = time.time_ns()
        m = schema.decode(schema.Command, sample.payload.to_bytes())
        rows.append((m.seq, m.stamp_ns, now))

    with open_session(Endpoints("router", listen=(router,))) as s:
        s.declare_subscriber(KEY, on)
        time.sleep(seconds)
    np.save(out, np.array(rows, dtype=np.int64))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--role", choices=("pub", "sub"), help=argparse.SUPPRESS)
    ap.add_argument("--router", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "pub":
        return publish(args.router, args.seconds, 1000.0)
    if args.role == "sub":
        return subscribe(args.router, Path(args.out), args.seconds)
    router = f"tcp/127.0.0.1:{free_port()}"
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "floor.npy"
        base = [sys.executable, "-m", "benchmarks.floor", "--router", router]
        sub = subprocess.Popen([*base, "--role", "sub", "--out", str(out), "--seconds", str(args.seconds + 4)], cwd=REPO)
        time.sleep(2.0)
        pub = subprocess.Popen([*base, "--role", "pub", "--seconds", str(args.seconds)], cwd=REPO)
        pub.wait()
        sub.wait()
        seq, stamp, recv = np.load(out).T
    lat = (recv - stamp) / 1e6
    lines = [
        f"`python -m benchmarks.floor --seconds {args.seconds:g}`, {time.strftime('%Y-%m-%d')}: a Command-sized message at",
        "1 kHz from a client process to a router process, same config and QoS as the planner's stream, no other work.",
        "",
        "| stream | messages | latency p50 (ms) | p99 | max | longest gap (ms) | lost |",
        "|---|---|---|---|---|---|---|",
        f"| bare Zenoh, 1 kHz | {len(seq)} | {np.median(lat):.3f} | {np.percentile(lat, 99):.3f} | {lat.max():.2f} | "
        f"{np.max(np.diff(recv)) / 1e6:.1f} | {int(seq.max()) + 1 - len(np.unique(seq))} |",
        "",
        "Compare with the 1 kHz rows of the runtime section: the planner and bridge's own cost is their p99 less this one.",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("Zenoh floor (`python -m benchmarks.floor`)", text)


if __name__ == "__main__":
    main()
