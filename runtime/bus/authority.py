"""A run's certificate authority: made in process, one certificate per identity, the CA's key never kept.

Beyond loopback a secured run's links are mutual TLS (``runtime/bus/zenoh_config.py``). Each run gets its own authority:
:func:`issue` makes a CA whose name says the run (``arcus run <run>/<robot>``), signs one certificate per identity
with the identity as its common name (what the hub's access control grants by), and drops the CA's private key, so
no one can issue another certificate for the run afterwards. The hub's certificate names the hosts it listens on
(members check it, so a process that binds the hub's port first cannot pose as it) and is the only one a server may
use; the members' certificates are for clients only. Keys are ECDSA P-256 (``cryptography``; not the ``openssl``
command: no key in an argv).

:func:`check` reads a certificate back (a bundle given to a command): issued by the run's authority, for that
identity, and valid now. It is the only module that imports ``cryptography``.
"""

from __future__ import annotations

import datetime
import ipaddress
from collections.abc import Iterable, Sequence

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from arcus.runtime.bus.security import HUB
from arcus.runtime.errors import InputError
from arcus.runtime.messages import Keys

__all__ = ["authority_name", "check", "issue", "valid_until"]

#: How far back a certificate's validity starts: hosts whose clocks differ by minutes still accept each other's.
_SKEW = datetime.timedelta(minutes=5)


def authority_name(keys: Keys) -> str:
    """The common name of ``keys``' run's CA."""
    return f"arcus run {keys.run_id}/{keys.robot}"


def _name(common: str) -> x509.Name:
    return x509.Name(
        [x509.NameAttribute(NameOID.ORGANIZATION_NAME, "arcus"), x509.NameAttribute(NameOID.COMMON_NAME, common)]
    )


def _pem_key(key: ec.EllipticCurvePrivateKey) -> str:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    ).decode()


def _pem(cert: x509.Certificate) -> str:
    return cert.public_bytes(serialization.Encoding.PEM).decode()


def _host_name(host: str) -> x509.GeneralName:
    bare = host.strip("[]")
    try:
        return x509.IPAddress(ipaddress.ip_address(bare))
    except ValueError:
        return x509.DNSName(bare)


def issue(
    keys: Keys, identities: Iterable[str], *, lifetime_s: float, hub_hosts: Sequence[str], now: datetime.datetime
) -> tuple[str, dict[str, tuple[str, str]]]:
    """Make the run's CA and a certificate for each identity and for the hub; return (CA PEM, identity -> (cert
    PEM, key PEM)). The CA's own key is not returned: it dies here.

    ``hub_hosts`` are the addresses or names the hub's certificate is for (where it listens); ``now`` is when the
    certificates start (less a few minutes of clock skew), ``lifetime_s`` how long they last.
    """
    start, end = now - _SKEW, now + datetime.timedelta(seconds=lifetime_s)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = _name(authority_name(keys))
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .sign(ca_key, hashes.SHA256())
    )
    issued: dict[str, tuple[str, str]] = {}
    for identity in (HUB, *identities):
        key = ec.generate_private_key(ec.SECP256R1())
        server = identity == HUB
        usage = ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH
        builder = (
            x509.CertificateBuilder()
            .subject_name(_name(identity))
            .issuer_name(ca_name)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
        )
        if server:
            names = list(dict.fromkeys(hub_hosts)) or ["127.0.0.1"]
            builder = builder.add_extension(x509.SubjectAlternativeName([_host_name(h) for h in names]), critical=False)
        issued[identity] = (_pem(builder.sign(ca_key, hashes.SHA256())), _pem_key(key))
    return _pem(ca), issued


def valid_until(certificate_pem: str) -> datetime.datetime:
    """When a certificate (PEM) stops being valid."""
    return x509.load_pem_x509_certificate(certificate_pem.encode()).not_valid_after_utc


def check(
    keys: Keys,
    authority_pem: str,
    identity: str,
    certificate_pem: str,
    key_pem: str,
    *,
    source: str,
    now: datetime.datetime,
) -> None:
    """Refuse a certificate that is not ``identity``'s from ``keys``' run's authority, valid at ``now``, with its key.

    Raises:
        InputError: naming ``source`` (the bundle) and what is wrong.
    """
    try:
        ca = x509.load_pem_x509_certificate(authority_pem.encode())
        cert = x509.load_pem_x509_certificate(certificate_pem.encode())
        key = serialization.load_pem_private_key(key_pem.encode(), password=None)
    except ValueError:
        raise InputError(source, "certificates", f"{identity}: not a PEM certificate and key") from None
    names = ca.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    if not names or names[0].value != authority_name(keys):
        raise InputError(source, "authority", f"not the authority of run {keys.run_id}/{keys.robot}")
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise InputError(source, "certificates", f"{identity}: not issued by this run's authority") from None
    common = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    if not common or common[0].value != identity:
        raise InputError(source, "certificates", f"{identity}: the certificate is someone else's")
    if key.public_key() != cert.public_key():
        raise InputError(source, "certificates", f"{identity}: the key is not the certificate's")
    if now > cert.not_valid_after_utc:
        when = cert.not_valid_after_utc.strftime("%Y-%m-%d %H:%M UTC")
        raise InputError(source, "certificates", f"{identity}: expired at {when}: the run is over, start a new one")
    if now < cert.not_valid_before_utc:
        raise InputError(source, "certificates", f"{identity}: not valid yet (is this host's clock right?)")
