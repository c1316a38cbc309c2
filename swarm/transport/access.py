"""Who may say what: Zenoh user-password authentication and access control for one run.

Every process of a run authenticates with its own user (``world``, ``netem``, ``robot-K``, and ``claimant`` for
robots started with ``--id auto``), checked by Zenoh itself against a dictionary held only by the listening
processes (world and netem in the direct topology, the router otherwise). Those listeners also enforce an
access-control list built here, default *deny*:

* world and netem (the infrastructure) may exchange anything under the run's prefix;
* robot K may publish only ``out/K`` (its radio batch and intent, to netem), subscribe only to ``obs/K`` and
  ``done``, declare only its own liveliness token ``alive/robot/K``, watch tokens, and query ``claim``;
* robot K receives only ``obs/K`` and ``done``;
* ``claimant`` may only query ``claim`` (world answers with an id and that robot's password).

So a process that publishes as robot 1 while being robot 2 is stopped at the first Zenoh hop (its ``out/1``
is never forwarded), a robot cannot put into another robot's inbox (``obs/J``: only world may publish it), and
a process without credentials cannot open a link at all. The decision is Zenoh's, made before our code runs;
the sender-versus-key checks in world and netem (``impostor`` counters) stay as a second line.

With ``tls/`` endpoints every link is also mutual TLS with per-run certificates (swarm.transport.certs); subjects are
then named by certificate common name, which Zenoh knows on both ends of a link (a user-password login is known
only to the side that accepted the link).

The config fragments are plain dicts; :mod:`swarm.transport.session` inserts them. :func:`write_secrets` and
:func:`export` are the I/O helpers (a private directory of password, key and certificate files).
"""

from __future__ import annotations

import base64
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from swarm.cli import MAX_SECRET_BYTES, PathError, read_bounded

USERS_FILE = "users.txt"
CA_FILE = "ca.pem"
CLAIMANT = "claimant"
ROUTER = "router"  # a standalone router's identity on tls/ endpoints; it has no rights of its own
INFRA = ("world", "netem")
#: Every message kind Zenoh 1.10's access control knows.
ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]
#: A listener that enforces the list: world and netem in the direct topology, the router otherwise.
LISTENERS = ("world", "netem", "router")


def _read(path: Path) -> str:
    """A credentials file's text: a regular file of at most 1 MiB (a FIFO there must not hang a process)."""
    return read_bounded(path, MAX_SECRET_BYTES).decode("utf-8", errors="replace")


def robot_user(k: int) -> str:
    return f"robot-{k}"


def users(robots: int) -> list[str]:
    """Every user name of a run with ``robots`` robots."""
    return [*INFRA, *(robot_user(k) for k in range(robots)), CLAIMANT, ROUTER]


def _rule(rid: str, flow: str, messages: list[str], keys: list[str]) -> dict:
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": keys}


def acl(prefix: str, robots: int, listener: str, by: str = "usernames") -> dict:
    """The ``access_control`` block for ``listener`` (world, netem or router) guarding keys under ``prefix``.

    ``prefix`` is ``mazeswarm/<run_id>`` for world and netem; a router shared by several runs uses
    ``mazeswarm/*`` (robot K of any run it serves has the same rights in its own run). ``by`` names subjects
    by ``usernames`` (user-password: known only on links the other side opened) or ``cert_common_names``
    (mutual TLS: known on every link).
    """
    if by not in ("usernames", "cert_common_names"):
        raise ValueError(f"unknown subject attribute {by!r}")
    if listener not in LISTENERS:
        raise ValueError(f"unknown listener {listener!r} (one of {', '.join(LISTENERS)})")
    p = prefix
    rules = [
        _rule("infra-in", "ingress", ALL_MESSAGES, [f"{p}/**"]),
        _rule("infra-out", "egress", ALL_MESSAGES, [f"{p}/**"]),
        # Declarations name keys only (all public in swarm.protocol); robots need them to see subscribers match.
        _rule("robot-see", "egress", ["declare_subscriber", "declare_queryable", "liveliness_token",
                                      "declare_liveliness_subscriber"], [f"{p}/**"]),
        _rule("robot-watch", "ingress", ["declare_liveliness_subscriber", "liveliness_query"], [f"{p}/alive/**"]),
        _rule("robot-claim", "ingress", ["query"], [f"{p}/claim"]),
        _rule("robot-claimed", "egress", ["reply"], [f"{p}/claim"]),
        _rule("robot-done", "egress", ["put"], [f"{p}/done"]),
    ]
    subjects = [{"id": u, by: [u]} for u in (*INFRA, CLAIMANT)]
    policies = [{"id": "infra", "subjects": list(INFRA), "rules": ["infra-in", "infra-out"]},
                {"id": CLAIMANT, "subjects": [CLAIMANT], "rules": ["robot-see", "robot-claim", "robot-claimed"]}]
    common = ["robot-see", "robot-watch", "robot-claim", "robot-claimed", "robot-done"]
    for k in range(robots):
        u = robot_user(k)
        own = [f"robot-{k}-alive"]
        rules.append(_rule(own[0], "ingress", ["liveliness_token"], [f"{p}/alive/robot/{k}"]))
        if listener in ("netem", "router"):  # its radio batch + intent goes to netem, and nowhere else
            own.append(f"robot-{k}-out")
            rules.append(_rule(own[-1], "ingress", ["put"], [f"{p}/out/{k}"]))
        if listener in ("world", "router"):  # its observation (with netem's deliveries) comes from world
            own += [f"robot-{k}-sub", f"robot-{k}-obs"]
            rules.append(_rule(own[-2], "ingress", ["declare_subscriber"], [f"{p}/obs/{k}", f"{p}/done"]))
            rules.append(_rule(own[-1], "egress", ["put"], [f"{p}/obs/{k}"]))
        subjects.append({"id": u, by: [u]})
        policies.append({"id": u, "subjects": [u], "rules": common + own})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


@dataclass(frozen=True)
class Secrets:
    """A directory of one run's credentials: ``<user>.pw`` files, and the listeners' ``users.txt``."""

    root: Path

    def _dir(self) -> None:
        if not self.root.is_dir():
            raise ValueError(f"{self.root}: not a directory (make one with python -m swarm.transport.access)")

    def password(self, user: str) -> str:
        self._dir()
        path = self.root / f"{user}.pw"
        try:
            pw = _read(path).strip()
        except PathError as e:
            raise ValueError(f"no password for {user!r}: cannot read {path} ({e.reason})") from None
        if not pw or any(c in pw for c in ":\n\r"):
            raise ValueError(f"{path}: not a password file (one line, no ':')")
        return pw

    @property
    def users_file(self) -> Path:
        """Zenoh's ``dictionary_file``: ``user:password`` lines (only world, netem and a router need it)."""
        self._dir()
        path = self.root / USERS_FILE
        try:
            lines = [ln for ln in _read(path).splitlines() if ln.strip()]
        except PathError as e:
            what = "missing" if not path.exists() else e.reason
            raise ValueError(f"{path}: {what} (a listener needs the run's users file)") from None
        if not lines or not all(ln.count(":") == 1 and ln.split(":")[0] and ln.split(":")[1] for ln in lines):
            raise ValueError(f"{path}: not a users file (user:password lines)")
        return path

    @property
    def has_tls(self) -> bool:
        return (self.root / CA_FILE).is_file()

    def _pem(self, name: str, marker: bytes) -> bytes:
        self._dir()
        path = self.root / name
        try:
            data = read_bounded(path, MAX_SECRET_BYTES)
        except PathError as e:
            raise ValueError(f"cannot read {path} ({e.reason}; tls/ endpoints need the run's certificates: "
                             f"python -m swarm.transport.access DIR --tls)") from None
        if marker not in data:
            raise ValueError(f"{path}: not a PEM {marker.decode().strip('- ')}")
        return data

    def ca(self) -> bytes:
        return self._pem(CA_FILE, b"-----BEGIN CERTIFICATE-----")

    def key_pair(self, user: str) -> tuple[bytes, bytes]:
        """``user``'s private key and certificate (PEM)."""
        return self._pem(f"{user}.key", b"PRIVATE KEY-----"), self._pem(f"{user}.pem", b"-----BEGIN CERTIFICATE-----")


def write_secrets(root: Path, robots: int, *, tls: bool = False) -> Secrets:
    """Create fresh random credentials for a run in ``root`` (made private: mode 0700, files 0600): a password
    per user and the listeners' ``users.txt``; with ``tls`` also a CA certificate (``ca.pem``) and a key and
    certificate per user (``<user>.key``, ``<user>.pem``; swarm.transport.certs) for ``tls/`` endpoints."""
    root.mkdir(parents=True, exist_ok=True)
    os.chmod(root, 0o700)
    names = users(robots)
    pw = {u: secrets.token_urlsafe(24) for u in names}
    for u, p in pw.items():
        _private_write(root / f"{u}.pw", p + "\n")
    _private_write(root / USERS_FILE, "".join(f"{u}:{p}\n" for u, p in pw.items()))
    if tls:
        from swarm.transport.certs import issue

        ca, pairs = issue(names)
        _private_write(root / CA_FILE, ca.decode())
        for u, (key, cert) in pairs.items():
            _private_write(root / f"{u}.key", key.decode())
            _private_write(root / f"{u}.pem", cert.decode())
    return Secrets(root)


def export(src: Secrets, dst: Path, names: list[str]) -> Secrets:
    """Copy the credentials of ``names`` from ``src`` into a private ``dst`` (what one host needs): passwords,
    and with TLS the CA certificate and each name's key and certificate."""
    dst.mkdir(parents=True, exist_ok=True)
    os.chmod(dst, 0o700)
    for u in names:
        _private_write(dst / f"{u}.pw", src.password(u) + "\n")
        if src.has_tls:
            key, cert = src.key_pair(u)
            _private_write(dst / f"{u}.key", key.decode())
            _private_write(dst / f"{u}.pem", cert.decode())
    if src.has_tls:
        _private_write(dst / CA_FILE, src.ca().decode())
    return Secrets(dst)


def _private_write(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(path, 0o600)


def tls_link(ca: bytes, key: bytes, cert: bytes) -> dict:
    """The ``transport/link/tls`` block: mutual TLS, this process's key and certificate for the links it
    accepts and opens, the run's CA to check the other side's. Host names are not checked (swarm.transport.certs)."""
    b64 = lambda data: base64.b64encode(data).decode()  # noqa: E731
    return {"root_ca_certificate_base64": b64(ca), "enable_mtls": True, "verify_name_on_connect": False,
            "listen_private_key_base64": b64(key), "listen_certificate_base64": b64(cert),
            "connect_private_key_base64": b64(key), "connect_certificate_base64": b64(cert)}


def usrpwd(user: str, password: str, dictionary: Path | None = None) -> dict:
    """The ``transport/auth/usrpwd`` block: who this process is, and (listeners) whom it accepts."""
    block = {"user": user, "password": password}
    if dictionary is not None:
        block["dictionary_file"] = str(dictionary)
    return block


def main(argv: list[str] | None = None) -> int:
    """``python -m swarm.transport.access DIR --robots N [--claimant-dir DIR2]``: fresh credentials for a run."""
    from swarm.cli import Parser, int_range, output_dir

    p = Parser(prog="python -m swarm.transport.access",
               description="Write fresh Zenoh credentials for a run (world, netem, robot-K, claimant).")
    p.add_argument("dir", type=output_dir,
                   help="directory for every password file and users.txt (world, netem, a router)")
    p.add_argument("--robots", type=int_range(1, 4096), required=True)
    p.add_argument("--claimant-dir", default=None, type=output_dir,
                   help="also write only the claimant's credentials here: all that robots started with --id auto need")
    p.add_argument("--tls", action="store_true",
                   help="also write a CA and a key + certificate per user, for tls/ endpoints (mutual TLS)")
    args = p.parse_args(argv)
    try:
        creds = write_secrets(Path(args.dir), args.robots, tls=args.tls)
        if args.claimant_dir:
            export(creds, Path(args.claimant_dir), [CLAIMANT])
    except OSError as e:
        p.error(f"cannot write credentials: {e}")
    print(f"wrote credentials for {args.robots} robots to {args.dir}"
          + (f" (claimant only: {args.claimant_dir})" if args.claimant_dir else ""))
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
