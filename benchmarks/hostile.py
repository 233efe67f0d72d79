"""The bridge under a flood: its loop, and the genuine stream, with a hostile client on every key.

    python -m benchmarks.hostile [--seconds 20] [--rounds 3]

Bridge and planner processes on 127.0.0.1 stream the paper path at 1 kHz. Side by
side in one run, interleaved over rounds: the stream alone, and the stream while a
second client process floods every key under the prefix with small garbage at
10 kHz (msgpack that is no message, wrong versions, odd-length arrays, over-long
strings, well-formed lies on `cmd`) and puts a 10 MiB payload on a key every 2 s.

Reported from the bridge's own record (`--stats`): the gaps between iterations of
its loop (the watchdog and the state publishing run there; one iteration a
millisecond), the genuine commands it accepted against those the planner sent, and
the hostile ones it accepted (none may be).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import msgspec
import numpy as np

from benchmarks.markdown import write_section
from glovebox.harness import REPO, Stack
from planner.planning import segment_times, stream_length
from wire import schema
from wire.session import Endpoints, open_session

TARGET = [0.0, 1.02]
SEGMENTS = 8
FLOOD_HZ = 10_000.0
BIG_EVERY_S = 2.0
KEYS = ("goal", "plan", "approve", "approved", "abort_not", "reset", "cmd", "state", "status", "reach", "alive/bridge")


def garbage(prefix: str) -> list[tuple[str, bytes]]:
    """Small payloads that are no message, on every key; abort is left alone (any payload there aborts)."""
    z = schema.pack
    lie = schema.Command(seq=2**62, stamp_ns=time.time_ns(), plan_id="x", q_des=z(np.zeros(8)), tau_ff=z(np.zeros(8)), phase=0.0)
    payloads = [
        b"\xc1",
        b"\x93\x01\x02\x03",
        msgspec.msgpack.encode({"version": 1, "seq": 1}),
        msgspec.msgpack.encode({"version": schema.VERSION, "q": b"\0" * 7}),
        msgspec.msgpack.encode({"version": schema.VERSION, "who": "w" * 2000}),
        schema.encode(lie),
    ]
    return [(f"{prefix}/{k}", p) for k in KEYS if k != "abort_not" for p in payloads]


def flood(router: str, prefix: str, seconds: float) -> None:
    """The hostile client: its own process, as an attacker's would be."""
    items = garbage(prefix)
    big = b"\0" * (10 << 20)
    with open_session(Endpoints.client("planner", router, secure=False)) as s:
        t0, dt, i = time.perf_counter(), 1.0 / FLOOD_HZ, 0
        next_big = t0
        while time.perf_counter() - t0 < seconds:
            key, payload = items[i % len(items)]
            s.put(key, payload)
            if time.perf_counter() >= next_big:
                s.put(f"{prefix}/cmd", big)
                s.put(f"{prefix}/plan", big)
                next_big += BIG_EVERY_S
            i += 1
            wait = t0 + i * dt - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
    print(f"flood: {i} payloads in {seconds:.0f} s", flush=True)


def run(tmp: Path, seconds: float, hostile: bool) -> dict:
    stats = tmp / f"stats-{hostile}-{time.monotonic_ns()}.npy"
    # plain tcp: the flood must reach the bridge, as it would from a process holding a certificate
    stack = Stack(
        tmp, secure=False, segment_time=seconds / SEGMENTS, bridge_args=["--stats", str(stats)], planner_args=["--rate", "1000"]
    )
    flooder = None
    try:
        plan = stack.goal(1, TARGET)
        assert plan.feasible and stack.approve(plan.plan_id).accepted
        stack.wait_mode("EXECUTING")
        if hostile:
            import subprocess

            cmd = [sys.executable, "-m", "benchmarks.hostile", "--flood", stack.router, stack.prefix, str(seconds + 2)]
            flooder = subprocess.Popen(cmd, cwd=REPO)
        end = stack.wait_done(seconds * 2 + 20)
    finally:
        if flooder is not None:
            flooder.wait(seconds + 30)
        stack.close()
    cmds = np.load(stats)
    gaps = np.load(stats.with_suffix(".gaps.npy")) / 1e6
    executing = gaps[len(gaps) // 10 :]  # past the start-up
    qs = np.array([schema.unpack(plan.start_q, 8), *(schema.unpack(w.q, 8) for w in plan.waypoints)])
    sent = stream_length(plan.rate_hz, segment_times(qs, plan.segment_s)) + 1  # what the planner streamed
    genuine = int(np.sum(cmds[:, 0] < 2**40))  # what reached the bridge: the flood's lies carry seq 2^62
    return {
        "hostile": hostile,
        "gap_p50": np.median(executing),
        "gap_p99": np.percentile(executing, 99),
        "gap_max": executing.max(),
        "genuine": sent,
        "received": genuine,
        "accepted": end.accepted,
        "lost": sent - end.accepted,
        "hostile_accepted": max(0, end.accepted - sent),
        "refused": end.rejected,
        "ended": end.mode if end.mode == "IDLE" else f"{end.mode}: {end.fault}",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--flood", nargs=3, metavar=("ROUTER", "PREFIX", "SECONDS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.flood:
        flood(args.flood[0], args.flood[1], float(args.flood[2]))
        return
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.rounds):
            for hostile in (False, True):
                rows.append(run(Path(d), args.seconds, hostile))
    lines = [
        f"`python -m benchmarks.hostile --seconds {args.seconds:g} --rounds {args.rounds}`, {time.strftime('%Y-%m-%d')}:",
        f"the paper path at 1 kHz, alone and under a flood ({FLOOD_HZ:.0f} small garbage payloads a second on every",
        f"key, a 10 MiB payload on `cmd` and on `plan` every {BIG_EVERY_S:g} s, from a second client process), interleaved.",
        "",
        "| run | flood | bridge loop gap p50 (ms) | p99 | max | genuine sent | received | accepted | lost | hostile accepted "
        "| refused | ended |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows, 1):
        lines.append(
            f"| {i} | {'on' if r['hostile'] else 'off'} | {r['gap_p50']:.3f} | {r['gap_p99']:.3f} | {r['gap_max']:.1f} | "
            f"{r['genuine']} | {r['received']} | {r['accepted']} | {r['lost']} | {r['hostile_accepted']} | {r['refused']} | "
            f"{r['ended']} |"
        )
    off = [r for r in rows if not r["hostile"]]
    on = [r for r in rows if r["hostile"]]
    added = [b["gap_p99"] - a["gap_p99"] for a, b in zip(off, on)]
    lost = sum(r["lost"] for r in on)
    accepted = sum(r["hostile_accepted"] for r in on)
    lines += [
        "",
        f"Added loop gap at p99, median over the rounds: {np.median(added):+.3f} ms (per round: "
        + ", ".join(f"{a:+.3f}" for a in added)
        + f"); longest gap with the flood {max(r['gap_max'] for r in on):.1f} ms, "
        + f"without {max(r['gap_max'] for r in off):.1f} ms.",
        f"Targets: <= 5 ms added at p99: {'met' if np.median(added) <= 5 else '**not met**'}; "
        f"0 genuine commands lost: {'met' if lost == 0 else f'**not met** ({lost})'}; "
        f"0 hostile accepted: {'met' if accepted == 0 else f'**not met** ({accepted})'}.",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("Hostile flood (`python -m benchmarks.hostile`)", text)


if __name__ == "__main__":
    main()
