"""The control path's process settings: prompt callbacks, SCHED_RR, and awake CPUs.

Each answers one way a command was measured late on this machine kind (a 2-core VM
with a software-rendered browser): the GIL held by another thread, a core taken by
an ordinary process, and an idle CPU slow to wake for the next message. A setting
the process may not make (no root, no CAP_SYS_NICE) is said once and skipped: the
safety logic never depends on it, only the latency does.
"""

from __future__ import annotations

import gc
import os
import struct
import sys
from collections.abc import Iterator
from contextlib import contextmanager

#: the GIL switch interval of the service processes (s)
SWITCH_INTERVAL_S = 2e-4
#: SCHED_RR priority of the control path (bridge process, planner's stream thread)
REALTIME_PRIORITY = 10
#: the kernel's PM QoS request for CPU wake-up latency (a 32-bit µs value, held while open)
CPU_DMA_LATENCY = "/dev/cpu_dma_latency"


def prompt_callbacks() -> None:
    """Make Zenoh callbacks prompt in this process.

    A callback waits for the GIL behind any computing thread for up to the switch
    interval, 5 ms by default: far over the command stream's 1 ms latency target.
    And a full garbage collection walks every object the process has built (the
    models, the NLPs): frozen after start-up, they are never walked again.
    """
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    gc.collect()
    gc.freeze()


def realtime(who: str) -> bool:
    """Put the calling thread (and the threads it starts later) on SCHED_RR.

    On a loaded machine (a software-rendered browser on 2 cores) an ordinary thread
    can wait tens of milliseconds for a core, past the bridge's 20 ms watchdog. Needs
    CAP_SYS_NICE; without it this says so once and goes on at normal priority.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(REALTIME_PRIORITY))
        return True
    except (PermissionError, OSError, AttributeError) as exc:
        print(f"{who}: real-time priority unavailable ({exc}); running at normal priority", file=sys.stderr, flush=True)
        return False


@contextmanager
def cpus_awake(who: str, enabled: bool = True, max_wakeup_us: int = 0) -> Iterator[bool]:
    """Hold a PM QoS request that CPUs wake within `max_wakeup_us` while the block runs.

    An idle CPU otherwise sleeps in its deepest idle state (on a VM, a halted vCPU)
    and takes 0.1-1 ms to wake for the next message: on this machine that was most
    of the command stream's p99 (bare Zenoh at 1 kHz, 1.3 ms p99 against 0.15 ms
    with the request; `python -m benchmarks.floor`). At 0 the idle CPUs poll
    instead, as cyclictest and real-time Linux set-ups do, at the price of power.
    The kernel drops the request when the file closes, also when the process dies.
    Yields whether the request is held.
    """
    if not enabled:
        yield False
        return
    try:
        fd = os.open(CPU_DMA_LATENCY, os.O_WRONLY)
    except OSError as exc:
        print(
            f"{who}: cannot keep the CPUs awake ({CPU_DMA_LATENCY}: {exc.strerror}; it needs root); "
            "idle CPUs may add up to ~1 ms to each message",
            file=sys.stderr,
            flush=True,
        )
        yield False
        return
    try:
        os.write(fd, struct.pack("i", max_wakeup_us))
        yield True
    finally:
        os.close(fd)
