"""A role's Zenoh config as a file: how a user's own tool (a notebook, a Foxglove bridge) joins the bus.

`glovebox credentials ROLE` writes `$GLOVEBOX_HOME/pki/ROLE.json5`, the very config the
product's own process of that role opens (wire.session.settings), with the paths of its
certificate and key. Any script connects with it:

    import zenoh
    session = zenoh.open(zenoh.Config.from_file(path))

`--export DIR` writes a role's key material for another machine into DIR/pki (ca.pem,
ROLE.pem, ROLE.key, never ca.key) and a config with the material inlined (base64), so
the one file works wherever it is copied. DIR is then that machine's $GLOVEBOX_HOME.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from wire import pki
from wire.home import write_private
from wire.session import Endpoints, inline, settings


def write(ep: Endpoints, export: Path | None = None) -> Path:
    """The config file of ep's role (made on first use, with the PKI); under `export` when given."""
    pki.ensure(ep.home, ep.router_names)
    if export is None:
        target = pki.directory(ep.home) / f"{ep.role}.json5"
        return write_private(target, _json5(ep.role, settings(ep)).encode())
    out = pki.export(ep.role, export, ep.home)
    cfg = inline(settings(dataclasses.replace(ep, home=export)))
    return write_private(out / f"{ep.role}.json5", _json5(ep.role, cfg).encode())


def _json5(role: str, cfg: dict) -> str:
    head = f"// the Zenoh config of a glovebox {role} (glovebox credentials {role}); keep it private: it holds a key\n"
    return head + json.dumps(cfg, indent=2) + "\n"
