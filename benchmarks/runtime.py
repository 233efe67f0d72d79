"""Runtime benchmark: the command stream, abort and loss of the planner, over real Zenoh.

    python -m benchmarks.runtime [--seconds 60] [--cycles 10]

Real bridge, planner and app processes on 127.0.0.1, a headless Chromium on the GUI,
and a probe session that decodes every state and command. Side by side in one run:

- the command stream, at 500 Hz and 1 kHz, with the planner's QoS (express,
  DROP, REAL_TIME) and with Zenoh's default QoS; at 1 kHz also without the
  browser, and with idle CPUs free to sleep (`--let-cpus-sleep`). One-way latency is the bridge's
  receipt time minus the planner's stamp (one machine, one clock); jitter is the
  spread of the bridge's inter-arrival times around the period; loss counts the
  sequence numbers that never arrived.
- going to hold, three ways: an abort put on `abort`; the planner SIGKILLed (the
  bridge sees its liveliness token go); and the planner SIGSTOPped, which a
  liveliness token does not reveal for a lease, so only the stream's silence tells:
  the bridge rides through on its verified plan (bridge.safety), then holds.
  Each is timed from the event to the bridge's own stamp of its mode change.
- side by side with the bridge as it was before the ride-through (`--ride-through-ms 0`:
  the 20 ms watchdog holds): interleaved 1 kHz streams (rows held on a stall), the same
  hold events, and a 50 ms SIGSTOP of the planner, which the ride-through should carry
  to the goal.
"""

from __future__ import annotations

import argparse
import collections
import re
import signal
import tempfile
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path

import numpy as np

from benchmarks.markdown import write_section
from glovebox.harness import FLAGS, VIEW, Stack, chromium, free_port, log_in, new_login, wait_for
from wire import schema

TARGET = [0.0, 1.02]
START = [0.0, 0.62]  # the paper path's start
SEGMENTS = 8  # the paper path's


@contextmanager
def browser_on(port: int, home: Path):
    """A headless Chromium showing the GUI for the whole block: the GUI's load on the machine.
    It logs in as an observer made in `home` (the app's $GLOVEBOX_HOME): it watches, as a second screen would."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), headless=True, args=FLAGS)
        page = browser.new_page(viewport=VIEW)
        log_in(page, new_login(home, port, f"bench{time.monotonic_ns()}", "observer"))
        page.get_by_text("planner alive · bridge alive").wait_for(timeout=60_000)
        try:
            yield page
        finally:
            browser.close()


#: the bridge before the ride-through: its flag, for the side-by-side rows
BEFORE = ["--ride-through-ms", "0"]
SKIPPED = re.compile(r"\((\d+) ticks skipped after stalls\)")


def stream(
    tmp: Path,
    rate: float,
    qos: str,
    seconds: float,
    browser: bool = True,
    awake: bool = True,
    secure: bool = True,
    ride: bool = True,
) -> dict:
    stats = tmp / f"stats-{qos}-{rate:.0f}-{time.monotonic_ns()}.npy"
    port = free_port()
    sleep = [] if awake else ["--let-cpus-sleep"]
    stack = Stack(
        tmp,
        watchdog_ms=None,
        ride_through_ms=None,
        segment_time=seconds / SEGMENTS,
        bridge_args=["--stats", str(stats), *sleep, *([] if ride else BEFORE)],
        planner_args=["--rate", str(rate), "--cmd-qos", qos, *sleep],
        app_port=port,
        secure=secure,
    )
    try:
        with browser_on(port, stack.home) if browser else nullcontext():
            plan = stack.goal(1, TARGET)
            assert plan.feasible and stack.approve(plan.plan_id).accepted
            stack.wait_mode("EXECUTING")
            stack.wait_done(seconds * 2 + 10)
            end = stack.state
            said = [m.text for m in stack.statuses if m.process == "planner"]
            ridden_max = max((st.ridden_ms for st in stack.states), default=0.0)
    finally:
        stack.close()
    # the planner skips the ticks a stall made it miss (planner_service.service): not lost on the bus
    skipped = sum(int(m.group(1)) for text in said if (m := SKIPPED.search(text)))
    seq, stamp, recv, busy = np.load(stats).T
    lat = (recv - stamp) / 1e6
    gaps = np.diff(recv) / 1e6 - 1e3 / rate
    return {
        "rate": rate,
        "qos": qos
        + ("" if secure else ", tcp (--insecure)")
        + ("" if browser else ", no browser")
        + ("" if awake else ", CPUs may sleep")
        + ("" if ride else ", **no ride-through** (before)"),
        "ride": ride,
        "n": len(seq),
        "p50": np.median(lat),
        "p99": np.percentile(lat, 99),
        "max": lat.max(),
        "jitter_p99": np.percentile(np.abs(gaps), 99),
        "lost": int(seq.max()) + 1 - len(np.unique(seq)) - skipped,  # gaps in what arrived; a hold ends the stream early
        "skipped": skipped,
        "rides": end.rides,
        "ridden_max": ridden_max,
        "rejected": end.rejected,
        "refusals": {r: n for r, n in end.refusals.items() if n},
        "ended": end.mode if end.mode == "IDLE" else f"{end.mode} at phase {end.phase:.2f}: {end.fault}",
        "held": end.mode != "IDLE",
        "gap_max": np.max(np.diff(recv)) / 1e6,
        "busy_p50": np.median(busy) / 1e6,
        "busy_p99": np.percentile(busy, 99) / 1e6,
    }


def _cycle_to_hold(stack: Stack, event) -> float:
    """Plan, approve, and once executing fire `event`; ms from it to the bridge's hold stamp."""
    for _attempt in range(3):
        plan = stack.goal(int(time.time_ns() % 2**31), TARGET)
        assert plan.feasible, plan.reason
        reply = stack.approve(plan.plan_id)
        if reply.accepted:
            break
        # e.g. a state from before the reset was planned from: plan again from the latest one
        print(f"benchmark: approval refused ({reply.reason}); planning again", flush=True)
        time.sleep(0.5)
    else:
        raise AssertionError(f"the bridge refused three plans: {reply.reason}")
    stack.wait_mode("EXECUTING")
    time.sleep(0.2)
    t0 = time.time_ns()
    mode = event()
    held = wait_for(lambda: stack.state if stack.state.mode == mode else None, 5, mode)
    return (held.mode_since_ns - t0) / 1e6


def _abort_stream(stack: Stack) -> None:
    """Abort, and wait until the planner's last word is that it stopped streaming."""
    stack.put(stack.keys.abort, schema.Abort(stamp_ns=time.time_ns(), who="benchmark", reason="end the stream"))

    def stopped() -> bool:
        said = [s for s in stack.statuses if s.process == "planner"]
        return bool(said) and said[-1].state == "IDLE"

    wait_for(stopped, 5, "the planner to stop streaming")


def _reset(stack: Stack) -> None:
    stack.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="benchmark"))
    stack.wait_mode("IDLE")


HOLDS = ("abort", "planner SIGKILL (liveliness)", "planner SIGSTOP (stream silent)")


def holds(tmp: Path, cycles: int, ride: bool = True) -> tuple[dict[str, np.ndarray], list[str]]:
    """ms from each event to the hold, by event; and how each 50 ms SIGSTOP of the planner ended."""
    out = {name: [] for name in HOLDS}
    stalls: list[str] = []
    port = free_port()
    stack = Stack(
        tmp, segment_time=0.5, app_port=port, watchdog_ms=None, ride_through_ms=None, bridge_args=[] if ride else BEFORE
    )
    with browser_on(port, stack.home):
        _holds(stack, cycles, out, stalls)
    return {k: np.array(v) for k, v in out.items()}, stalls


def _stall_50ms(stack: Stack) -> str:
    """Plan, approve, SIGSTOP the planner for 50 ms mid-motion: how the motion ended."""
    plan = stack.goal(int(time.time_ns() % 2**31), TARGET)
    assert plan.feasible and stack.approve(plan.plan_id).accepted, plan.reason
    stack.wait_mode("EXECUTING")
    time.sleep(0.5)
    stack.procs["planner"].send_signal(signal.SIGSTOP)
    time.sleep(0.05)
    stack.procs["planner"].send_signal(signal.SIGCONT)
    end = stack.wait_done(20)
    if end.mode == "IDLE":
        return "IDLE at the goal"
    said = [line for line in stack.log("bridge").splitlines() if "rejected" not in line][-3:]
    return f"{end.mode}: {end.fault} (the bridge's last lines: {' | '.join(said)})"


def _recover(stack: Stack) -> None:
    """After a motion that did not end IDLE: stop the stream, and reset until the bridge is IDLE
    (a FAULT whose measured ZMP is still outside r_s latches again at once: then say so)."""
    _abort_stream(stack)
    for _ in range(3):
        stack.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="benchmark"))
        try:
            stack.wait_mode("IDLE", timeout=3)
            return
        except AssertionError:
            pass
    raise AssertionError(f"the bridge stays {stack.state.mode} after three resets: {stack.state.fault}")


def _holds(stack: Stack, cycles: int, out: dict, stalls: list[str]) -> None:
    try:
        for _ in range(cycles):

            def abort():
                stack.put(stack.keys.abort, schema.Abort(stamp_ns=time.time_ns(), who="benchmark"))
                return "ABORTED"

            out["abort"].append(_cycle_to_hold(stack, abort))
            _reset(stack)

            def stop():
                stack.procs["planner"].send_signal(signal.SIGSTOP)
                return "HOLD"

            out["planner SIGSTOP (stream silent)"].append(_cycle_to_hold(stack, stop))
            stack.procs["planner"].send_signal(signal.SIGCONT)
            _abort_stream(stack)
            _reset(stack)

            stalls.append(_stall_50ms(stack))
            print(f"benchmark: 50 ms stall: {stalls[-1]}", flush=True)
            if stack.state.mode != "IDLE":
                _recover(stack)
            elif schema.unpack(stack.state.object, 3)[1] > 0.8:  # back to the start: the next cycle plans the same path
                plan = stack.goal(int(time.time_ns() % 2**31), START)
                assert plan.feasible and stack.approve(plan.plan_id).accepted
                stack.wait_mode("EXECUTING")
                stack.wait_done(20)

            def kill():
                stack.procs["planner"].send_signal(signal.SIGKILL)
                return "HOLD"

            out["planner SIGKILL (liveliness)"].append(_cycle_to_hold(stack, kill))
            stack.procs["planner"].wait()
            _reset(stack)
            stack.alive["planner"] = False
            stack.start("planner", ["planner", "--prefix", stack.prefix, "--connect", stack.router, "--segment-time", "0.5"])
            wait_for(lambda: stack.alive.get("planner"), 60, "the restarted planner")
    finally:
        stack.close()


def _by_rule(refusals: dict[str, int]) -> str:
    return f" ({', '.join(f'{rule} {n}' for rule, n in sorted(refusals.items()))})" if refusals else ""


def _stalls(who: str, ends: list[str]) -> str:
    """How a set of 50 ms stalls ended, in words: how many at the goal, and how the others held."""
    held = collections.Counter(x.split(" (the bridge's")[0].split(": no valid")[0] for x in ends if x != "IDLE at the goal")
    others = f" ({', '.join(f'{n} {why}' for why, n in sorted(held.items()))})" if held else ""
    return f"{who} {len(ends) - sum(held.values())} of {len(ends)} ended IDLE at the goal{others}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each stream")
    ap.add_argument("--cycles", type=int, default=10, help="repetitions of each hold event")
    # the median of 3 outlasts one stall of this shared machine; of 2 it is their mean
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the mTLS / tcp pair (no browser)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        streams = [stream(tmp, rate, qos, args.seconds) for rate in (500.0, 1000.0) for qos in ("realtime", "default")]
        pairs = []  # (mTLS + ACL, tcp), no browser, interleaved: the bus's own cost, side by side
        for _ in range(args.rounds):
            pairs.append((stream(tmp, 1000.0, "realtime", args.seconds, browser=False),
                          stream(tmp, 1000.0, "realtime", args.seconds, browser=False, secure=False)))  # fmt: skip
        streams += [r for pair in pairs for r in pair]
        streams.append(stream(tmp, 1000.0, "realtime", args.seconds, awake=False))
        versus = []  # (with the ride-through, before it), 1 kHz with the browser, interleaved
        for _ in range(args.rounds):
            versus.append((stream(tmp, 1000.0, "realtime", args.seconds),
                           stream(tmp, 1000.0, "realtime", args.seconds, ride=False)))  # fmt: skip
        streams += [r for pair in versus for r in pair]
        hold, stalls = holds(tmp, args.cycles)
        hold_before, stalls_before = holds(tmp, args.cycles, ride=False)
    lines = [
        f"`python -m benchmarks.runtime --seconds {args.seconds:g} --cycles {args.cycles} --rounds {args.rounds}`, "
        f"{time.strftime('%Y-%m-%d')}.",
        "",
        "Bridge, planner and app as processes on 127.0.0.1 (bridge as router; mutual TLS with the router's access",
        "control unless a row says tcp), a headless Chromium showing the",
        "GUI throughout (software WebGL: it takes most of a core), and a probe client decoding every state and command.",
        "Bridge per command: its time in the command callback (decode, every check of bridge.safety, the robot), on",
        "its own clock.",
        "",
        f"Command stream, {args.seconds:g} s of the paper path per row:",
        "",
        "| rate | cmd QoS | commands | latency p50 (ms) | p99 | max | jitter p99 (ms) | longest gap (ms) | lost "
        "| skipped | rides (longest, ms) | rejected | bridge per command p50 (ms) | p99 | ended |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in streams:
        lines.append(
            f"| {r['rate']:.0f} Hz | {r['qos']} | {r['n']} | {r['p50']:.3f} | {r['p99']:.3f} | {r['max']:.2f} | "
            f"{r['jitter_p99']:.3f} | {r['gap_max']:.1f} | {r['lost']} | {r['skipped']} | "
            f"{r['rides']} ({r['ridden_max']:.1f}) | {r['rejected']}{_by_rule(r['refusals'])} | {r['busy_p50']:.3f} | "
            f"{r['busy_p99']:.3f} | {r['ended']} |"
        )
    for rate in (500.0, 1000.0):
        ours, base = (next(r for r in streams if r["rate"] == rate and r["qos"] == q) for q in ("realtime", "default"))
        lines.append("")
        lines.append(f"At {rate:.0f} Hz, p99 latency default/realtime = {base['p99'] / ours['p99']:.2f}x.")
    lines += [
        "",
        "Lost: seqs that never reached the bridge, less those the planner skipped after a stall (it goes on at the",
        "tick due, not in a burst). Rides: the bridge's ride-throughs (bridge.safety), and the longest.",
        "",
        f"Time to hold, {args.cycles} cycles each, from the event to the bridge's stamp of its mode change, with the",
        "ride-through (the product) and before it (`--ride-through-ms 0`), one stack each, one after the other:",
        "",
        "| event | with: median (ms) | p95 | max | before: median (ms) | p95 | max |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in HOLDS:
        v, b = hold[name], hold_before[name]
        lines.append(
            f"| {name} | {np.median(v):.2f} | {np.percentile(v, 95):.2f} | {v.max():.2f} "
            f"| {np.median(b):.2f} | {np.percentile(b, 95):.2f} | {b.max():.2f} |"
        )
    lines += ["", f"A 50 ms SIGSTOP of the planner mid-motion, {args.cycles} times: " + _stalls("with the ride-through", stalls)
              + "; " + _stalls("before it", stalls_before) + "."]  # fmt: skip
    ours = [r for r in streams if r["ride"]]
    before = [r for r in streams if not r["ride"]]
    held = sum(r["held"] for r in ours)
    lines += [
        "",
        f"Rows that ended in HOLD: with the ride-through {held} of {len(ours)} (target 0"
        + (": met" if held == 0 else ": **not met**")
        + f"); before it {sum(r['held'] for r in before)} of {len(before)}. Interleaved 1 kHz pairs with the browser, "
        "p99 latency with / before: " + ", ".join(f"{a['p99']:.3f} / {b['p99']:.3f}" for a, b in versus) + " ms.",
    ]
    kill, stop = np.median(hold["planner SIGKILL (liveliness)"]), np.median(hold["planner SIGSTOP (stream silent)"])
    stop_before = np.median(hold_before["planner SIGSTOP (stream silent)"])
    kill_before = np.median(hold_before["planner SIGKILL (liveliness)"])
    lines += [
        "",
        f"Median SIGSTOP -> hold with / before the ride-through: {stop / stop_before:.1f}x ({stop:.1f} / "
        f"{stop_before:.1f} ms: the ride-through's 100 ms, the period and the 4 ms margin, against the 20 ms "
        f"watchdog). SIGKILL -> hold with / before: {kill / kill_before:.2f}x ({kill:.1f} / {kill_before:.1f} ms).",
        "",
    ]
    fast = next(r for r in streams if r["rate"] == 1000.0 and r["qos"] == "realtime")
    quiet, asleep = pairs[0][0], next(r for r in streams if "CPUs may sleep" in r["qos"])
    added = [tls["p99"] - tcp["p99"] for tls, tcp in pairs]
    lines += [
        f"mTLS + access control against plain tcp, 1 kHz, no browser, {args.rounds} interleaved rounds: p99 "
        + ", ".join(f"{tls['p99']:.3f} / {tcp['p99']:.3f}" for tls, tcp in pairs)
        + f" ms; added p99, median over rounds {np.median(added):+.3f} ms (target <= 0.05: "
        + ("met" if np.median(added) <= 0.05 else "**not met**")
        + "). Bridge per command p50 "
        + ", ".join(f"{tls['busy_p50']:.3f} / {tcp['busy_p50']:.3f}" for tls, tcp in pairs)
        + " ms.",
        "",
    ]
    lines += [
        f"1 kHz p99 with the browser / without: {fast['p99'] / quiet['p99']:.2f}x ({fast['p99']:.3f} / {quiet['p99']:.3f} ms).",
        f"1 kHz p99 with CPUs free to sleep (`--let-cpus-sleep`) / held awake (the default): "
        f"{asleep['p99'] / fast['p99']:.2f}x ({asleep['p99']:.3f} / {fast['p99']:.3f} ms).",
        "",
    ]
    lines += [
        "Targets: 1 kHz p99 <= 1 ms and nothing lost: "
        + ("met" if fast["p99"] <= 1.0 and fast["lost"] == 0 else f"**not met** (p99 {fast['p99']:.3f} ms, lost {fast['lost']})")
        + f"; abort -> hold <= 5 ms: {'met' if np.median(hold['abort']) <= 5 else '**not met**'} (median); "
        + f"SIGKILL -> hold <= 25 ms: {'met' if kill <= 25 else '**not met**'} (median)."
    ]
    text = "\n".join(lines)
    print(text)
    write_section("Runtime (`python -m benchmarks.runtime`)", text)


if __name__ == "__main__":
    main()
