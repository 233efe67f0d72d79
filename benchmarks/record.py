"""Recorder overhead: the 1 kHz command stream with and without `glovebox record`, in one run.

    python -m benchmarks.record [--seconds 20] [--pairs 6]

Bridge and planner processes on 127.0.0.1 stream the paper path at 1 kHz; the
recorder, when on, subscribes to every key. Reported: the bridge's one-way command
latency (p50, p99) without and with it, the recorder's CPU (user + system, share of
one core, from /proc), and the MCAP file's growth per minute of execution.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.markdown import write_section
from glovebox.harness import Stack, wait_for

TARGET = [0.0, 1.02]
SEGMENTS = 8


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(tmp: Path, seconds: float, record: bool) -> dict:
    stats = tmp / f"stats-{record}.npy"
    stack = Stack(
        tmp,
        segment_time=seconds / SEGMENTS,
        bridge_args=["--stats", str(stats)],
        planner_args=["--rate", "1000"],
        watchdog_ms=None,
        ride_through_ms=None,
    )
    out = tmp / f"rec-{record}"
    try:
        if record:
            stack.start("recorder", ["record", "--prefix", stack.prefix, "--connect", stack.router, "--out", str(out)])
            wait_for(lambda: stack.alive.get("recorder"), 30, "the recorder")
        plan = stack.goal(1, TARGET)
        assert plan.feasible and stack.approve(plan.plan_id).accepted
        stack.wait_mode("EXECUTING")
        t0, c0 = time.monotonic(), _cpu_s(stack.procs["recorder"].pid) if record else 0.0
        size0 = sum(f.stat().st_size for f in out.glob("*.mcap")) if record else 0
        end = stack.wait_done(seconds * 2 + 10)
        elapsed = time.monotonic() - t0
        cpu = (_cpu_s(stack.procs["recorder"].pid) - c0) / elapsed if record else 0.0
        time.sleep(1.0)  # the last flush
        size = (sum(f.stat().st_size for f in out.glob("*.mcap")) - size0) if record else 0
    finally:
        stack.close()
    seq, stamp, recv, busy = np.load(stats).T
    lat = (recv - stamp) / 1e6
    ended = end.mode if end.mode == "IDLE" else f"{end.mode} at phase {end.phase:.2f}: {end.fault}"
    return {
        "ended": ended,
        "record": record,
        "lat": lat,
        "n": len(seq),
        "p50": np.median(lat),
        "p99": np.percentile(lat, 99),
        "cpu": cpu,
        "mb_min": size / 1e6 / elapsed * 60,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="length of each stream")
    ap.add_argument("--pairs", type=int, default=6, help="off/on pairs, interleaved, so drift hits both alike")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        runs = [run(Path(d), args.seconds, r) for _ in range(args.pairs) for r in (False, True)]
    off = [r for r in runs if not r["record"]]
    on = [r for r in runs if r["record"]]
    pooled = {k: np.concatenate([r["lat"] for r in v]) for k, v in (("off", off), ("on", on))}
    p99 = {k: np.percentile(v, 99) for k, v in pooled.items()}
    pair_added = [b["p99"] - a["p99"] for a, b in zip(off, on)]
    lines = [
        f"`python -m benchmarks.record --seconds {args.seconds:g} --pairs {args.pairs}`, {time.strftime('%Y-%m-%d')}: "
        f"the paper path at 1 kHz, {args.pairs} interleaved off/on pairs of {args.seconds:g} s.",
        "",
        "| run | recorder | commands | latency p50 (ms) | p99 (ms) | recorder CPU (of a core) | MCAP MB per minute | ended |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(runs):
        lines.append(
            f"| {i + 1} | {'on' if r['record'] else 'off'} | {r['n']} | {r['p50']:.3f} | {r['p99']:.3f} | "
            + (f"{100 * r['cpu']:.0f}% | {r['mb_min']:.1f} |" if r["record"] else "– | – |")
            + f" {r['ended']} |"
        )
    added, typical = p99["on"] - p99["off"], float(np.median(pair_added))
    lines += [
        "",
        f"Added p99, median over the pairs: {typical:+.3f} ms. Per pair: "
        + ", ".join(f"{x:+.3f}" for x in pair_added)
        + f" ms. Pooled p99: off {p99['off']:.3f} ms, on {p99['on']:.3f} ms, added {added:+.3f} ms "
        f"(ratio {p99['on'] / p99['off']:.2f}x); one VM stall in one run moves the pooled figure, the median is robust to it.",
        f"Target: <= 0.1 ms added at p99: {'met' if typical <= 0.1 else '**not met**'} (median over pairs); "
        f"the pairs spread {np.ptp(pair_added):.2f} ms, so read it with that resolution.",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("Recorder (`python -m benchmarks.record`)", text)


if __name__ == "__main__":
    main()
