"""Recorder overhead: the 1 kHz command stream with and without `glovebox record`, in one run.

    python -m benchmarks.record [--seconds 60]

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
from tests.stack import Stack, wait_for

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
    seq, stamp, recv = np.load(stats).T
    lat = (recv - stamp) / 1e6
    ended = end.mode if end.mode == "IDLE" else f"{end.mode} at phase {end.phase:.2f}: {end.fault}"
    return {
        "ended": ended,
        "record": record,
        "n": len(seq),
        "p50": np.median(lat),
        "p99": np.percentile(lat, 99),
        "cpu": cpu,
        "mb_min": size / 1e6 / elapsed * 60,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        off, on = (run(Path(d), args.seconds, r) for r in (False, True))
    added = on["p99"] - off["p99"]
    lines = [
        f"`python -m benchmarks.record --seconds {args.seconds:g}`, {time.strftime('%Y-%m-%d')}: "
        f"the paper path at 1 kHz, {args.seconds:g} s.",
        "",
        "| recorder | commands | latency p50 (ms) | p99 (ms) | recorder CPU (share of a core) | MCAP MB per minute | ended |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in (off, on):
        lines.append(
            f"| {'on' if r['record'] else 'off'} | {r['n']} | {r['p50']:.3f} | {r['p99']:.3f} | "
            + (f"{100 * r['cpu']:.0f}% | {r['mb_min']:.1f} |" if r["record"] else "– | – |")
            + f" {r['ended']} |"
        )
    lines += [
        "",
        f"Added p99 latency: {added:+.3f} ms (target <= 0.1 ms: {'met' if added <= 0.1 else '**not met**'}); "
        f"p99 ratio on/off {on['p99'] / off['p99']:.2f}x.",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("Recorder (`python -m benchmarks.record`)", text)


if __name__ == "__main__":
    main()
