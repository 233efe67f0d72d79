"""The bus's local PKI: a certificate authority and one certificate per role, made on first use.

Under `$GLOVEBOX_HOME/pki` (wire.home), the directory 0700 and every file 0600:

    ca.pem  ca.key          the stack's CA: ECDSA P-256, 10 years. ca.key stays on the
                            machine that made it; `export` never copies it. The bridge's
                            router trusts this CA alone.
    ROLE.pem  ROLE.key      one per role of the stack (bridge, planner, app, recorder,
                            relay), CN = the role (what the router's ACL reads), ECDSA
                            P-256, 1 year (never past the CA's end).
                            bridge: EKU serverAuth, a SAN per name the router is dialled by;
                            every other role: EKU clientAuth, so the bridge's certificate
                            cannot be used to connect as a client, nor a client's to serve.
    observers/              a CA of its own for the observers, the least trusted role:
      ca.pem ca.key         the observers' CA, which the bridge's router does not trust, so
                            no observer certificate can open a session there (and take one of
                            the router's max_sessions from the stack's own processes);
      observer.pem .key     the observers' certificate (clientAuth);
      relay-server.pem .key the relay's listener (serverAuth, the router's names): observers
                            connect to the relay (glovebox.relay), never to the router.
    relay-trust.pem         both CAs: what the relay trusts (the router above it, the
                            observers below).

Why ECDSA P-256 in unencrypted PKCS#8: Zenoh's TLS link (rustls, ring) verifies P-256,
P-384, Ed25519 and RSA, and loads PKCS#1, PKCS#8 and SEC1 keys, never encrypted ones;
P-256 is the smallest and quickest of those.

There is no revocation: Zenoh 1.10 accepts a `crl` endpoint parameter and ignores it.
A leaked key means a new CA (`rotate`) and every role's certificate issued again.

A machine that runs only some roles (another machine of a several-machine set-up) has
no ca.key: it holds what `export` wrote for its roles, and `credential` uses that.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from wire.errors import WireError
from wire.home import home, locked, private_dir, write_private

#: the router's role: the bridge's session is the router
ROUTER_ROLE = "bridge"
#: the observers' role: its certificate is of the observers' own CA, and it connects to the relay
OBSERVER_ROLE = "observer"
#: the relay's role, towards the router: a client with the observers' rights (wire.access)
RELAY_ROLE = "relay"
#: the roles of the stack's CA, which the router trusts
STACK_ROLES = (ROUTER_ROLE, "planner", "app", "recorder", RELAY_ROLE)
#: the relay's listener, of the observers' CA: what an observer's session checks it dials
RELAY_SERVER = "relay-server"
#: every role a certificate is made for; the CN of each is its name
ROLES = (*STACK_ROLES, OBSERVER_ROLE)
#: the observers' CA's directory under the PKI's, and what it issues
OBSERVERS = "observers"
OBSERVER_CERTS = (RELAY_SERVER, OBSERVER_ROLE)
#: the certificates that serve (EKU serverAuth, the router's names)
SERVERS = (ROUTER_ROLE, RELAY_SERVER)
#: both CAs in one file: what the relay trusts
RELAY_TRUST = "relay-trust.pem"
#: the names the router's certificate always carries: what the embedded default dials
LOCAL_NAMES = ("127.0.0.1", "localhost")
CA_DAYS = 3650
LEAF_DAYS = 365
#: a certificate is made valid from this long ago, so a peer whose clock is a little behind takes it
BACKDATE = dt.timedelta(hours=1)
#: a role's certificate this close to its end is issued again by `ensure`
RENEW_BEFORE = dt.timedelta(days=30)


class PkiError(WireError):
    """The credentials cannot be made or used as asked."""


@dataclass(frozen=True)
class Credential:
    """One role's files: the CA's certificate (to trust), the role's certificate and key (to present)."""

    role: str
    ca: Path
    cert: Path
    key: Path

    def days_left(self) -> float:
        """Days until the role's certificate ends."""
        cert = x509.load_pem_x509_certificate(self.cert.read_bytes())
        return (cert.not_valid_after_utc - _now()).total_seconds() / 86400


def directory(base: Path | None = None) -> Path:
    """The PKI directory: `pki/` under `base` (default $GLOVEBOX_HOME)."""
    return (base or home()) / "pki"


def credential(role: str, base: Path | None = None) -> Credential:
    """The role's credential as it is on this machine; PkiError naming what to do when it is missing.

    `relay-server` is the relay's listener: a credential of the observers' CA, like an observer's."""
    if role != RELAY_SERVER:
        _check_role(role)
    d = directory(base)
    if role in OBSERVER_CERTS:
        d = d / OBSERVERS
    c = Credential(role, d / "ca.pem", d / f"{role}.pem", d / f"{role}.key")
    missing = [p.name for p in (c.ca, c.cert, c.key) if not p.is_file()]
    if missing:
        raise PkiError(
            f"no {role} credentials in {d} (missing {', '.join(missing)}). On the machine that holds the CA, run "
            f"`glovebox credentials {role} --export DIR` and copy DIR here as $GLOVEBOX_HOME"
        )
    return c


def ensure(base: Path | None = None, router_names: Iterable[str] = ()) -> Path:
    """Make the CA and every role's certificate on first use; returns the PKI directory.

    Issues a role's certificate again when it is missing or ends within RENEW_BEFORE,
    and the router's when it lacks one of `router_names` (it then names the old ones and
    the new: the clients trust the CA, not the certificate, and need nothing new).
    On a machine without the CA it only checks that its roles' files are there. Safe
    to call from several processes at once: one makes, the others wait for it.
    """
    d = directory(base)
    with locked(private_dir(d) / ".lock"):  # processes started together make one CA, not three
        if (d / OBSERVERS / "ca.pem").exists() and not (d / OBSERVERS / "ca.key").exists() and not (d / "ca.pem").exists():
            return d  # an observer's credentials exported here, and nothing else
        wanted = set(LOCAL_NAMES) | set(router_names)
        for legacy in (d / f"{OBSERVER_ROLE}.pem", d / f"{OBSERVER_ROLE}.key"):
            # an observer's certificate of the stack's CA, from before the observers had their own: the
            # router would take its sessions. Gone here; a copy exported before is revoked only by `rotate`
            legacy.unlink(missing_ok=True)
        stack = _ensure_ca(d, STACK_ROLES, wanted, "glovebox local CA")
        if stack and _ensure_ca(private_dir(d / OBSERVERS), OBSERVER_CERTS, wanted, "glovebox observers CA"):
            trust = (d / "ca.pem").read_bytes() + (d / OBSERVERS / "ca.pem").read_bytes()
            if not (d / RELAY_TRUST).exists() or (d / RELAY_TRUST).read_bytes() != trust:
                write_private(d / RELAY_TRUST, trust)
    return d


def _ensure_ca(d: Path, roles: Iterable[str], wanted: set[str], name: str) -> bool:
    """One CA's directory: the CA and its roles' certificates made, or renewed; False where the CA
    is not on this machine (its roles' files were exported here: it issues nothing)."""
    if not (d / "ca.key").exists():
        if (d / "ca.pem").exists():
            return False
        if any((d / f"{r}.pem").exists() for r in roles):
            raise PkiError(f"{d} holds certificates but no CA; refusing to make a new CA over them (see `rotate`)")
        _make_ca(d, name)
    for role in roles:
        cert = d / f"{role}.pem"
        stale = not (cert.exists() and (d / f"{role}.key").exists())
        names: set[str] = set()
        if not stale:
            loaded = x509.load_pem_x509_certificate(cert.read_bytes())
            stale = loaded.not_valid_after_utc - _now() < RENEW_BEFORE
            if role in SERVERS:
                names = set(router_names_of(loaded))
                stale = stale or not wanted <= names
        if stale:
            _issue(d, role, sorted(wanted | names) if role in SERVERS else ())
    return True


def export(role: str, out: Path, base: Path | None = None) -> Path:
    """Copy what another machine needs to run `role` into `out/pki`: ca.pem, ROLE.pem, ROLE.key; never ca.key.

    An observer's are of the observers' CA, under observers/; the relay's are both its own and its
    listener's (observers/relay-server), and both CAs.

    `out` is then that machine's $GLOVEBOX_HOME. Returns out/pki.
    """
    d, src_dir = directory(out), directory(base)
    private_dir(out)
    private_dir(d)
    files = []
    for r in (role, RELAY_SERVER) if role == RELAY_ROLE else (role,):  # the relay serves the observers too
        c = credential(r, base)
        files += [c.ca, c.cert, c.key]
    if role == RELAY_ROLE:
        files.append(src_dir / RELAY_TRUST)
    for src in files:  # an observer's under observers/, as on this machine
        target = d / src.relative_to(src_dir)
        private_dir(target.parent)
        write_private(target, src.read_bytes())
    return d


def rotate(base: Path | None = None, router_names: Iterable[str] = ()) -> Path:
    """A new CA and every role's certificate again: the only revocation Zenoh 1.10 has."""
    d = directory(base)
    with locked(private_dir(d) / ".lock"):  # processes started together make one CA, not three
        for p in [*d.glob("*.pem"), *d.glob("*.key"), *d.glob(f"{OBSERVERS}/*.pem"), *d.glob(f"{OBSERVERS}/*.key")]:
            p.unlink()
    return ensure(base, router_names)


def router_names_of(cert: x509.Certificate) -> list[str]:
    """The IPs and DNS names a router's certificate is valid for."""
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    return [str(v) for v in san.get_values_for_type(x509.IPAddress)] + list(san.get_values_for_type(x509.DNSName))


def private_problems(base: Path | None = None) -> list[str]:
    """The PKI's directory or files that others may read; [] when all is private."""
    d = directory(base)
    return [str(p) for p in (d, *d.rglob("*")) if p.stat().st_mode & 0o077]


# -- making them ---------------------------------------------------------------------------
def _check_role(role: str) -> None:
    if role not in ROLES:
        raise PkiError(f"unknown role {role!r}; the roles are {', '.join(ROLES)}")


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def _make_ca(d: Path, name: str) -> None:
    key = ec.generate_private_key(ec.SECP256R1())
    now = _now()
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(name))
        .issuer_name(_name(name))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - BACKDATE)
        .not_valid_after(now + dt.timedelta(days=CA_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_usage(cert_sign=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    write_private(d / "ca.key", _key_pem(key))
    write_private(d / "ca.pem", cert.public_bytes(serialization.Encoding.PEM))


def _issue(d: Path, role: str, names: Iterable[str]) -> None:
    ca_key = serialization.load_pem_private_key((d / "ca.key").read_bytes(), None)
    ca = x509.load_pem_x509_certificate((d / "ca.pem").read_bytes())
    key = ec.generate_private_key(ec.SECP256R1())
    now = _now()
    server = role in SERVERS
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(role))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - BACKDATE)
        .not_valid_after(min(now + dt.timedelta(days=LEAF_DAYS), ca.not_valid_after_utc))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_usage(cert_sign=False), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH]),
            critical=False,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
    )
    if server:
        builder = builder.add_extension(x509.SubjectAlternativeName([_san(n) for n in names]), critical=False)
    cert = builder.sign(ca_key, hashes.SHA256())
    write_private(d / f"{role}.key", _key_pem(key))
    write_private(d / f"{role}.pem", cert.public_bytes(serialization.Encoding.PEM))


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "glovebox"), x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _usage(cert_sign: bool) -> x509.KeyUsage:
    return x509.KeyUsage(
        digital_signature=not cert_sign,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=False,
        key_cert_sign=cert_sign,
        crl_sign=cert_sign,
        encipher_only=False,
        decipher_only=False,
    )


def _san(name: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(name))
    except ValueError:
        return x509.DNSName(name)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
