"""The machine's floor for the command stream: bare Zenoh between two processes, no work.

    python -m benchmarks.floor [--seconds 60]

A publisher process puts a Command-sized message (the planner's encoding, its
session config and QoS) at 1 kHz, and a subscriber process (a router, like the
bridge) records each arrival; nothing else runs. Its p99 is what the runtime's
1 kHz p99 (benchmarks.runtime) can at best reach on this machine.

Side by side, interleaved in rounds: plain tcp with idle CPUs free to sleep (the OS
default); plain tcp with both processes holding them awake (`wire.realtime.cpus_awake`,
what bridge and planner do unless --let-cpus-sleep); and the product's bus, mutual TLS
with the router's access control and size limits (wire.session, wire.access), awake.
The cost of mTLS and the ACL is the last row's p99 less the second's, per round.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

from benchmarks.markdown import write_section
from glovebox.harness import REPO, free_port
from wire import pki, schema
from wire.keys import Keys
from wire.realtime import cpus_awake, prompt_callbacks, realtime
from wire.session import Endpoints, open_session

PREFIX = "floor"
KEY = Keys(PREFIX).cmd  # the planner's right under the ACL, as in the product
VARIANTS = {  # name: (CPUs held awake, mTLS + access control)
    "tcp, CPUs may sleep (OS default)": (False, False),
    "tcp, CPUs held awake (bridge, planner default)": (True, False),
    "mTLS + access control, CPUs held awake (the product)": (True, True),
}


def publish(router: str, seconds: float, rate: float, awake: bool) -> None:
    prompt_callbacks()
    realtime("floor publisher")
    qos = dict(congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True)
    with (
        cpus_awake("floor publisher", awake),
        open_session(Endpoints.client("planner", router, secure=router.startswith("tls/"), prefix=PREFIX)) as s,
        s.declare_publisher(KEY, **qos) as pub,
    ):
        q = schema.pack(np.zeros(8))
        t0, dt = time.perf_counter(), 1.0 / rate
        for seq in range(int(seconds * rate)):
            msg = schema.Command(seq=seq, stamp_ns=time.time_ns(), plan_id="floor", q_des=q, tau_ff=q, phase=0.0)
            pub.put(schema.encode(msg))
            wait = t0 + (seq + 1) * dt - time.perf_counter()
            if wait > 0:
                time.sleep(wait)


def subscribe(router: str, out: Path, seconds: float, awake: bool) -> None:
    prompt_callbacks()
    realtime("floor subscriber")
    rows = []

    def on(sample):
        now = time.time_ns()
        m = schema.decode(schema.Command, sample.payload.to_bytes())
        rows.append((m.seq, m.stamp_ns, now))

    router_ep = Endpoints.router(router, secure=router.startswith("tls/"), prefix=PREFIX)
    with cpus_awake("floor subscriber", awake), open_session(router_ep) as s, s.declare_subscriber(KEY, on):
        time.sleep(seconds)
    np.save(out, np.array(rows, dtype=np.int64))


def run(seconds: float, awake: bool, secure: bool, tmp: Path) -> np.ndarray:
    """(seq, stamp, receipt) ns of one stream."""
    router = f"{'tls' if secure else 'tcp'}/127.0.0.1:{free_port()}"
    out = tmp / f"floor-{time.monotonic_ns()}.npy"
    base = [sys.executable, "-m", "benchmarks.floor", "--router", router] + (["--awake"] if awake else [])
    env = dict(os.environ, GLOVEBOX_HOME=str(tmp / "home"))
    sub = subprocess.Popen([*base, "--role", "sub", "--out", str(out), "--seconds", str(seconds + 4)], cwd=REPO, env=env)
    time.sleep(2.0)
    pub = subprocess.Popen([*base, "--role", "pub", "--seconds", str(seconds)], cwd=REPO, env=env)
    pub.wait()
    sub.wait()
    return np.load(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="total stream time per variant")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds; each stream is seconds/rounds long")
    ap.add_argument("--role", choices=("pub", "sub"), help=argparse.SUPPRESS)
    ap.add_argument("--router", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--awake", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "pub":
        return publish(args.router, args.seconds, 1000.0, args.awake)
    if args.role == "sub":
        return subscribe(args.router, Path(args.out), args.seconds, args.awake)
    runs: dict[str, list[np.ndarray]] = {name: [] for name in VARIANTS}
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "home").mkdir(mode=0o700)
        pki.ensure(Path(d) / "home")
        for _ in range(args.rounds):
            for name, (awake, secure) in VARIANTS.items():
                runs[name].append(run(args.seconds / args.rounds, awake, secure, Path(d)))
    lines = [
        f"`python -m benchmarks.floor --seconds {args.seconds:g} --rounds {args.rounds}`, {time.strftime('%Y-%m-%d')}: "
        "a Command-sized message at 1 kHz from a client process",
        "to a router process, same config and QoS as the planner's stream, no other work; the variants interleaved",
        f"in {args.rounds} rounds and pooled.",
        "",
        "| stream | messages | latency p50 (ms) | p99 | p99.9 | max | over 1 ms | longest gap (ms) | lost |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    p99 = {}
    for name, parts in runs.items():
        seq = np.concatenate([r[:, 0] for r in parts])
        lat = np.concatenate([(r[:, 2] - r[:, 1]) / 1e6 for r in parts])
        gap = max(np.max(np.diff(r[:, 2])) / 1e6 for r in parts)
        lost = sum(int(r[:, 0].max()) + 1 - len(np.unique(r[:, 0])) for r in parts)
        p99[name] = np.percentile(lat, 99)
        lines.append(
            f"| {name} | {len(seq)} | {np.median(lat):.3f} | {p99[name]:.3f} | {np.percentile(lat, 99.9):.3f} | "
            f"{lat.max():.2f} | {np.mean(lat > 1.0):.2%} | {gap:.1f} | {lost} |"
        )
    sleep, awake, secure = p99.values()
    tcp_name, tls_name = list(VARIANTS)[1:]
    added = [
        np.percentile((b[:, 2] - b[:, 1]) / 1e6, 99) - np.percentile((a[:, 2] - a[:, 1]) / 1e6, 99)
        for a, b in zip(runs[tcp_name], runs[tls_name])
    ]
    lines += [
        "",
        f"p99 asleep/awake: {sleep / awake:.1f}x. mTLS + access control / tcp, p99: {secure / awake:.2f}x; added p99, "
        f"median over rounds {np.median(added):+.3f} ms (per round: {', '.join(f'{a:+.3f}' for a in added)}), pooled "
        f"{secure - awake:+.3f} ms. Target <= 0.05 ms added: "
        + ("met" if np.median(added) <= 0.05 else "**not met**")
        + " (median over rounds).",
        "Compare with the 1 kHz rows of the runtime section: the planner and bridge's own cost is their p99 less the "
        "awake rows'.",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("Zenoh floor (`python -m benchmarks.floor`)", text)


if __name__ == "__main__":
    main()
