"""The local PKI (wire.pki): made on first use, private, one CA, the right certificate for each role."""

import ipaddress
import multiprocessing
import stat

import pytest
from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from wire import pki


def _cert(path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_first_use_makes_two_cas_and_a_private_certificate_per_role(tmp_path):
    d = pki.ensure(tmp_path)
    assert pki.private_problems(tmp_path) == []
    assert stat.S_IMODE(d.stat().st_mode) == 0o700 and stat.S_IMODE((d / pki.OBSERVERS).stat().st_mode) == 0o700
    assert {p.name for p in d.glob("*.key")} == {"ca.key", *(f"{r}.key" for r in pki.STACK_ROLES)}
    assert {p.name for p in (d / pki.OBSERVERS).glob("*.key")} == {"ca.key", "observer.key", "relay-server.key"}
    ca, observers = _cert(d / "ca.pem"), _cert(d / pki.OBSERVERS / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca and ca.subject != observers.subject
    for role in (*pki.ROLES, pki.RELAY_SERVER):
        c = pki.credential(role, tmp_path)
        cert = _cert(c.cert)
        # the observers' certificates are of their own CA, which the router does not trust
        cert.verify_directly_issued_by(ca if role in pki.STACK_ROLES else observers)  # raises if another CA signed it
        assert _cert(c.ca) == (ca if role in pki.STACK_ROLES else observers)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == role  # what the ACL reads
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        want = ExtendedKeyUsageOID.SERVER_AUTH if role in pki.SERVERS else ExtendedKeyUsageOID.CLIENT_AUTH
        assert list(eku) == [want]
        assert stat.S_IMODE(c.key.stat().st_mode) == 0o600
        assert 360 < c.days_left() <= 365
    for server in ("bridge.pem", f"{pki.OBSERVERS}/relay-server.pem"):
        assert set(pki.router_names_of(_cert(d / server))) == {"127.0.0.1", "localhost"}
    trust = x509.load_pem_x509_certificates((d / pki.RELAY_TRUST).read_bytes())
    assert trust == [ca, observers]  # the relay trusts the router above it and the observers below


def test_a_second_call_changes_nothing(tmp_path):
    d = pki.ensure(tmp_path)
    before = {p.name: p.read_bytes() for p in d.glob("*.pem")}
    pki.ensure(tmp_path)
    assert {p.name: p.read_bytes() for p in d.glob("*.pem")} == before


def test_a_new_router_name_issues_only_the_servers_certificates_again(tmp_path):
    d = pki.ensure(tmp_path)
    before = {str(p.relative_to(d)): p.read_bytes() for p in d.rglob("*.pem")}
    pki.ensure(tmp_path, ["10.77.0.1", "bridge.internal"])
    after = {str(p.relative_to(d)): p.read_bytes() for p in d.rglob("*.pem")}
    assert sorted(n for n in before if before[n] != after[n]) == ["bridge.pem", "observers/relay-server.pem"]
    assert set(pki.router_names_of(_cert(d / "bridge.pem"))) == {"127.0.0.1", "localhost", "10.77.0.1", "bridge.internal"}
    san = _cert(d / "bridge.pem").extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert ipaddress.ip_address("10.77.0.1") in san.get_values_for_type(x509.IPAddress)


def test_an_export_holds_one_role_and_never_the_cas_key(tmp_path):
    pki.ensure(tmp_path / "bridge-machine")
    out = pki.export("planner", tmp_path / "planner-machine", tmp_path / "bridge-machine")
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["ca.pem", "planner.key", "planner.pem"]
    assert pki.private_problems(tmp_path / "planner-machine") == []
    pki.ensure(tmp_path / "planner-machine")  # there it issues nothing: it has no CA key
    assert not (out / "ca.key").exists()
    assert (
        pki.credential("planner", tmp_path / "planner-machine").cert.read_bytes()
        == (tmp_path / "bridge-machine" / "pki" / "planner.pem").read_bytes()
    )
    with pytest.raises(pki.PkiError, match=r"no app credentials .*glovebox credentials app --export DIR"):
        pki.credential("app", tmp_path / "planner-machine")


def test_an_observers_export_holds_its_own_ca_and_nothing_of_the_stacks(tmp_path):
    pki.ensure(tmp_path / "bridge-machine")
    out = pki.export("observer", tmp_path / "laptop", tmp_path / "bridge-machine")
    held = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and not p.name.startswith("."))
    assert held == ["observers/ca.pem", "observers/observer.key", "observers/observer.pem"]
    pki.ensure(tmp_path / "laptop")  # issues nothing there: no stack CA is made beside an observer's files
    assert not (out / "ca.pem").exists() and not (out / "ca.key").exists()
    assert (
        pki.credential("observer", tmp_path / "laptop").ca.read_bytes()
        == (tmp_path / "bridge-machine" / "pki" / "observers" / "ca.pem").read_bytes()
    )


def test_certificates_without_their_ca_are_not_covered_by_a_new_one(tmp_path):
    d = pki.ensure(tmp_path)
    (d / "ca.key").unlink()
    (d / "ca.pem").unlink()
    with pytest.raises(pki.PkiError, match="no CA; refusing to make a new CA over them"):
        pki.ensure(tmp_path)


def test_rotate_makes_a_new_ca_and_issues_every_role_again(tmp_path):
    d = pki.ensure(tmp_path)
    old = {p.name: p.read_bytes() for p in d.glob("*.pem")}
    pki.rotate(tmp_path)
    new = {p.name: p.read_bytes() for p in d.glob("*.pem")}
    assert set(new) == set(old) and all(new[n] != old[n] for n in old)
    with pytest.raises((InvalidSignature, ValueError)):  # an old certificate is no longer the CA's
        x509.load_pem_x509_certificate(old["app.pem"]).verify_directly_issued_by(_cert(d / "ca.pem"))


def test_an_unknown_role_is_refused_by_name(tmp_path):
    with pytest.raises(pki.PkiError, match="unknown role 'admin'; the roles are bridge, planner, app, recorder, relay, observer"):
        pki.credential("admin", tmp_path)


def _ensure(base) -> None:
    pki.ensure(base)


def test_processes_started_together_make_one_ca(tmp_path):
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_ensure, args=(tmp_path,)) for _ in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    ca = _cert(tmp_path / "pki" / "ca.pem")
    for role in pki.STACK_ROLES:
        _cert(tmp_path / "pki" / f"{role}.pem").verify_directly_issued_by(ca)
    observers = _cert(tmp_path / "pki" / pki.OBSERVERS / "ca.pem")
    _cert(pki.credential("observer", tmp_path).cert).verify_directly_issued_by(observers)


def test_an_observer_certificate_of_the_stacks_ca_from_before_is_removed(tmp_path):
    d = pki.ensure(tmp_path)
    (d / "observer.pem").write_bytes((d / "planner.pem").read_bytes())  # as an older PKI had it: the stack's CA
    (d / "observer.key").write_bytes((d / "planner.key").read_bytes())
    pki.ensure(tmp_path)
    assert not (d / "observer.pem").exists() and not (d / "observer.key").exists()
    _cert(pki.credential("observer", tmp_path).cert).verify_directly_issued_by(_cert(d / pki.OBSERVERS / "ca.pem"))
