"""Certificates for Zenoh's TLS transport with mutual authentication (``tls/`` endpoints, swarm.transport.access).

One throw-away certificate authority per run signs one certificate per user (common name = the user name:
``world``, ``netem``, ``robot-K``, ``claimant``); its private key is never written, so nobody can add an
identity later. Both ends of a link present a certificate, so each side knows who the other is, and the access
list can name subjects by ``cert_common_names`` on accepted *and* opened links alike. Pure: returns PEM bytes.
"""

from __future__ import annotations

import datetime

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

VALID_DAYS = 30


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _builder(subject: str, issuer: x509.Name, key, days: int) -> x509.CertificateBuilder:
    now = datetime.datetime.now(datetime.timezone.utc)
    return (x509.CertificateBuilder().subject_name(_name(subject)).issuer_name(issuer).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=days)))


def issue(names: list[str], days: int = VALID_DAYS) -> tuple[bytes, dict[str, tuple[bytes, bytes]]]:
    """A new CA and a (private key, certificate) pair per name, all PEM: ``(ca_pem, {name: (key, cert)})``.

    Host names are not checked (processes connect with ``verify_name_on_connect`` off): who may connect is
    decided by the CA signature and the common name, not by DNS, so the same files work on loopback, in
    containers and across hosts.
    """
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (_builder("mazeswarm-ca", _name("mazeswarm-ca"), ca_key, days)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .sign(ca_key, hashes.SHA256()))
    out = {}
    for n in names:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (_builder(n, ca.subject, key, days)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                # rustls (Zenoh's TLS) insists on a subject alternative name; the common name carries identity.
                .add_extension(x509.SubjectAlternativeName([x509.DNSName(n)]), critical=False)
                .sign(ca_key, hashes.SHA256()))
        out[n] = (key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                    serialization.NoEncryption()),
                  cert.public_bytes(serialization.Encoding.PEM))
    return ca.public_bytes(serialization.Encoding.PEM), out
