"""Three machines: bridge, planner and app each in a network namespace of its own, joined by veth
pairs through a switch namespace, each with only its role's exported credentials; a goal,
its preview, the approval and the motion, over mutual TLS across them. The observers' relay
runs on the bridge's machine, and an observer on the app's reads the bus through it.

Needs root (`ip netns`); CI runs as root. Nothing is added to the root namespace, and
every namespace is deleted on every path.
"""

import json
import os
import shutil
import subprocess
import sys
import uuid

import pytest
from cryptography import x509

from glovebox.harness import REPO, free_port, wait_for
from wire import pki

ADDRESS = {"bridge": "10.77.0.1", "planner": "10.77.0.2", "app": "10.77.0.3"}
PORT = 7447  # the product's: each namespace has its ports to itself
RELAY_PORT = 7448

pytestmark = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("ip") is None,
    reason="network namespaces need root and iproute2 (CI runs as root; apt-get install -y iproute2)",
)


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture
def machines():
    """Namespace names by role, the switch between them made and removed."""
    tag = uuid.uuid4().hex[:4]
    switch = f"gbx{tag}-sw"
    ns = {role: f"gbx{tag}-{role}" for role in ADDRESS}
    try:
        _ip("netns", "add", switch)
        _ip("-n", switch, "link", "add", "br0", "type", "bridge")
        _ip("-n", switch, "link", "set", "br0", "up")
        for role, address in ADDRESS.items():
            _ip("netns", "add", ns[role])
            _ip("-n", ns[role], "link", "add", "eth0", "type", "veth", "peer", "name", f"p{tag}{role[:3]}")
            _ip("-n", ns[role], "link", "set", f"p{tag}{role[:3]}", "netns", switch)
            _ip("-n", switch, "link", "set", f"p{tag}{role[:3]}", "master", "br0")
            _ip("-n", switch, "link", "set", f"p{tag}{role[:3]}", "up")
            _ip("-n", ns[role], "addr", "add", f"{address}/24", "dev", "eth0")
            _ip("-n", ns[role], "link", "set", "eth0", "up")
            _ip("-n", ns[role], "link", "set", "lo", "up")
        yield ns
    finally:
        for name in [*ns.values(), switch]:
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
    left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert f"gbx{tag}" not in left


def _export(issuer, role: str, out, router: str) -> None:
    """`glovebox credentials ROLE --export DIR` on the machine that holds the CA, as a user runs it."""
    cmd = [sys.executable, "-m", "glovebox.cli", "credentials", role, "--export", str(out), "--router-name", ADDRESS["bridge"]]
    cmd += ["--listen", router] if role == "bridge" else ["--connect", router] if role != "relay" else []
    run = subprocess.run(cmd, cwd=REPO, env=dict(os.environ, GLOVEBOX_HOME=str(issuer)), capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert not (out / "pki" / "ca.key").exists()  # the CA's key never leaves its machine


def _on(ns: str, home, args: list[str], log) -> subprocess.Popen:
    cmd = ["ip", "netns", "exec", ns, "env", f"GLOVEBOX_HOME={home}", "PYTHONUNBUFFERED=1", sys.executable, *args]
    return subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)


def test_goal_preview_approve_and_motion_across_three_machines_over_mtls(machines, tmp_path):
    router, prefix = f"tls/{ADDRESS['bridge']}:{PORT}", f"test/{uuid.uuid4().hex[:8]}"
    issuer = tmp_path / "issuer"
    issuer.mkdir(mode=0o700)
    homes = {role: tmp_path / f"machine-{role}" for role in ADDRESS}
    for role, home in homes.items():
        _export(issuer, role, home, router)
    relay = f"tls/{ADDRESS['bridge']}:{RELAY_PORT}"
    # the relay on the bridge's machine, an observer on the app's: each a $GLOVEBOX_HOME of its own
    homes["relay"], homes["observer"] = tmp_path / "machine-bridge-relay", tmp_path / "machine-app-observer"
    _export(issuer, "relay", homes["relay"], router)
    _export(issuer, "observer", homes["observer"], relay)
    procs, logs = {}, {role: tmp_path / f"{role}.log" for role in (*ADDRESS, "relay")}
    glovebox = ["-m", "glovebox.cli"]
    common = ["--prefix", prefix]
    try:
        with open(logs["bridge"], "w") as log:
            procs["bridge"] = _on(machines["bridge"], homes["bridge"], [*glovebox, "bridge", *common, "--listen", router], log)
        # the clients exit when there is no router to connect to: the bridge first, as `glovebox up` does
        wait_for(lambda: "bridge: up" in logs["bridge"].read_text(), 60, "the bridge's router")
        with open(logs["relay"], "w") as log:
            args = [*glovebox, "relay", *common, "--listen", relay, "--connect", router]
            procs["relay"] = _on(machines["bridge"], homes["relay"], args, log)
        with open(logs["planner"], "w") as log:
            args = [*glovebox, "planner", *common, "--connect", router, "--segment-time", "0.3"]
            procs["planner"] = _on(machines["planner"], homes["planner"], args, log)
        with open(logs["app"], "w") as log:
            args = [*glovebox, "app", *common, "--connect", router, "--port", str(free_port())]
            procs["app"] = _on(machines["app"], homes["app"], args, log)
        drive = subprocess.run(
            ["ip", "netns", "exec", machines["app"], "env", f"GLOVEBOX_HOME={homes['app']}", sys.executable, "-m",
             "tests.system.machine_driver", router, prefix],
            cwd=REPO, capture_output=True, text=True, timeout=180,
        )  # fmt: skip
        logs_text = "\n".join(f"--- {r}\n{p.read_text()[-3000:]}" for r, p in logs.items())
        seen = json.loads(drive.stdout.strip().splitlines()[-1]) if drive.stdout.strip() else {}
        assert seen.get("ok"), f"{drive.stdout}\n{drive.stderr[-2000:]}\n{logs_text}"
        assert seen["alive"] == ["app", "bridge", "planner"] and seen["feasible"] and seen["final_error"] <= 0.01
        assert {"EXECUTING", "IDLE"} <= set(seen["modes"])

        # from the app's machine, a session with no certificate is refused by the router
        code = (
            "import json, sys, zenoh\n"
            "from wire.session import Endpoints, settings\n"
            f"cfg = settings(Endpoints.client('app', {router!r}, prefix={prefix!r}))\n"
            "tls = cfg['transport']['link']['tls']\n"
            "tls.pop('connect_private_key'); tls.pop('connect_certificate'); tls['enable_mtls'] = False\n"
            "try:\n    zenoh.open(zenoh.Config.from_json5(json.dumps(cfg))); print('connected')\n"
            "except zenoh.ZError:\n    print('refused')\n"
        )
        run = subprocess.run(
            ["ip", "netns", "exec", machines["app"], "env", f"GLOVEBOX_HOME={homes['app']}", sys.executable, "-c", code],
            cwd=REPO, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert run.stdout.strip() == "refused", run.stdout + run.stderr

        # an observer on the app's machine reads the bridge's state through the relay, and its
        # certificate (of the observers' CA) is refused by the router itself
        code = (
            "import dataclasses, time\n"
            "from wire.session import Endpoints, open_session\n"
            f"ep = Endpoints.client('observer', {relay!r}, prefix={prefix!r})\n"
            "got = []\n"
            "with open_session(ep) as s:\n"
            f"    s.declare_subscriber({prefix!r} + '/state', lambda _: got.append(1))\n"
            "    time.sleep(2.0)\n"
            "print(len(got))\n"
            "try:\n"
            f"    open_session(dataclasses.replace(ep, connect=({router!r},))); print('connected')\n"
            "except Exception:\n    print('refused')\n"
        )
        run = subprocess.run(
            ["ip", "netns", "exec", machines["app"], "env", f"GLOVEBOX_HOME={homes['observer']}", sys.executable, "-c", code],
            cwd=REPO, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        states, router_said = (run.stdout.split() + ["", ""])[:2]
        assert states.isdigit() and int(states) >= 150 and router_said == "refused", run.stdout + run.stderr
        assert all(p.poll() is None for p in procs.values()), logs_text  # nothing fell over
        bridge_cert = x509.load_pem_x509_certificate(pki.credential("bridge", homes["bridge"]).cert.read_bytes())
        assert {ADDRESS["bridge"], "127.0.0.1"} <= set(pki.router_names_of(bridge_cert))
    finally:
        for p in procs.values():
            p.terminate()
        for p in procs.values():
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
