"""The control path's process settings, against the real kernel interfaces."""

import os
import struct
import sys

import pytest

from wire.realtime import CPU_DMA_LATENCY, SWITCH_INTERVAL_S, cpus_awake, prompt_callbacks


def _cpu_latency_us() -> int:
    """The kernel's effective PM QoS CPU latency target: reading the device gives it."""
    fd = os.open(CPU_DMA_LATENCY, os.O_RDONLY)
    try:
        return struct.unpack("i", os.read(fd, 4))[0]
    finally:
        os.close(fd)


def test_disabled_requests_nothing():
    with cpus_awake("test", enabled=False) as held:
        assert held is False


@pytest.mark.skipif(not os.path.exists(CPU_DMA_LATENCY), reason="this kernel has no PM QoS device")
def test_the_request_holds_while_open_and_goes_with_the_block(capsys):
    if not os.access(CPU_DMA_LATENCY, os.W_OK):
        with cpus_awake("test") as held:
            assert held is False
        assert "cannot keep the CPUs awake" in capsys.readouterr().err
        return
    before = _cpu_latency_us()
    if before == 0:
        pytest.skip("another process (a running bridge?) holds the CPUs awake: ours cannot be told apart")
    with cpus_awake("test", max_wakeup_us=0) as held:
        assert held is True
        assert _cpu_latency_us() == 0
    assert _cpu_latency_us() == before


def test_prompt_callbacks_shortens_the_gil_switch_interval():
    old = sys.getswitchinterval()
    try:
        prompt_callbacks()
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)
    finally:
        sys.setswitchinterval(old)
