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
import errno
import json
import os
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from swarm.paths import MAX_SECRET_BYTES, PathError, read_bounded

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
    """One run's credentials: ``<user>.pw`` password files, the listeners' ``users.txt`` and, for TLS, the CA
    certificate and each user's key and certificate. Either a directory of those files (``root``: written by
    ``python -m swarm.transport.access DIR``, for compose and hand-assembled runs) or the same files held in
    memory (``files``: what the launcher hands each child on an inherited descriptor, so that no secret is
    ever written to disk and none outlives the run, however it ends; see :func:`open_secrets`)."""

    root: Path | None = None
    files: Mapping[str, str] | None = field(default=None, repr=False)

    def _where(self, name: str) -> str:
        return str(self.root / name) if self.root is not None else f"the handed-over credentials ({name})"

    def _read(self, name: str) -> str:
        if self.files is not None:
            if name not in self.files:
                raise OSError(2, "not handed over")
            return self.files[name]
        if not self.root.is_dir():
            raise ValueError(f"{self.root}: not a directory (make one with python -m swarm.transport.access)")
        try:  # a regular file of at most 1 MiB: a FIFO planted here must not hang the process
            return read_bounded(self.root / name, MAX_SECRET_BYTES).decode("utf-8", errors="replace")
        except PathError as e:
            raise OSError(errno.ENOENT if not (self.root / name).exists() else errno.EINVAL, e.reason) from None

    def has(self, name: str) -> bool:
        if self.files is not None:
            return name in self.files
        return (self.root / name).is_file()

    def password(self, user: str) -> str:
        name = f"{user}.pw"
        try:
            pw = self._read(name).strip()
        except OSError as e:
            raise ValueError(f"no password for {user!r}: cannot read {self._where(name)} ({e.strerror})") from None
        if not pw or any(c in pw for c in ":\n\r"):
            raise ValueError(f"{self._where(name)}: not a password file (one line, no ':')")
        return pw

    @property
    def users_file(self) -> Path:
        """Zenoh's ``dictionary_file``: ``user:password`` lines (only world, netem and a router need it). In
        memory, an anonymous memory file (memfd) this process holds open, named by its /proc/self/fd path."""
        try:
            text = self._read(USERS_FILE)
        except OSError:
            raise ValueError(f"{self._where(USERS_FILE)}: missing (a listener needs the run's users file)") from None
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if not lines or not all(ln.count(":") == 1 and ln.split(":")[0] and ln.split(":")[1] for ln in lines):
            raise ValueError(f"{self._where(USERS_FILE)}: not a users file (user:password lines)")
        if self.root is not None:
            return self.root / USERS_FILE
        return _memory_file(USERS_FILE, text)

    @property
    def has_tls(self) -> bool:
        return self.has(CA_FILE)

    def _pem(self, name: str, marker: bytes) -> bytes:
        try:
            data = self._read(name).encode()
        except OSError as e:
            raise ValueError(f"cannot read {self._where(name)} ({e.strerror}; tls/ endpoints need the run's "
                             f"certificates: python -m swarm.transport.access DIR --tls)") from None
        if marker not in data:
            raise ValueError(f"{self._where(name)}: not a PEM {marker.decode().strip('- ')}")
        return data

    def ca(self) -> bytes:
        return self._pem(CA_FILE, b"-----BEGIN CERTIFICATE-----")

    def key_pair(self, user: str) -> tuple[bytes, bytes]:
        """``user``'s private key and certificate (PEM)."""
        return self._pem(f"{user}.key", b"PRIVATE KEY-----"), self._pem(f"{user}.pem", b"-----BEGIN CERTIFICATE-----")

    def subset(self, names: list[str]) -> dict[str, str]:
        """The files that ``names`` need (their passwords, and with TLS the CA and their keys and
        certificates), for handing over to one process."""
        out: dict[str, str] = {}
        for u in names:
            out[f"{u}.pw"] = self._read(f"{u}.pw")
            if self.has_tls:
                out[f"{u}.key"], out[f"{u}.pem"] = self._read(f"{u}.key"), self._read(f"{u}.pem")
        if self.has_tls:
            out[CA_FILE] = self._read(CA_FILE)
        return out


#: memfds this process keeps open for Zenoh (a dictionary_file path must stay readable while sessions open).
_MEMORY_FILES: dict[str, int] = {}


def _memory_file(name: str, text: str) -> Path:
    if name not in _MEMORY_FILES:
        fd = os.memfd_create(f"mazeswarm-{name}", 0)  # no MFD_CLOEXEC needed: only this process reads it
        os.write(fd, text.encode())
        _MEMORY_FILES[name] = fd
    return Path(f"/proc/self/fd/{_MEMORY_FILES[name]}")


MAX_HANDOVER_BYTES = 1 << 20
_OPENED: dict[str, Secrets] = {}


def open_secrets(spec: str) -> Secrets:
    """The credentials ``--auth`` names: a directory, or ``fd:N``, an inherited descriptor holding them as a
    JSON object {file name: text} (read once, then closed; the same object for every later call).

    Raises:
        ValueError: A descriptor that cannot be read or does not hold credentials.
    """
    if spec in _OPENED:
        return _OPENED[spec]
    if spec.startswith("fd:"):
        try:
            fd = int(spec[3:])
            with os.fdopen(fd, "rb", closefd=True) as f:
                data = f.read(MAX_HANDOVER_BYTES + 1)
            files = json.loads(data)
        except (ValueError, OSError) as e:
            raise ValueError(f"--auth {spec}: cannot read the handed-over credentials ({e})") from None
        if len(data) > MAX_HANDOVER_BYTES or not isinstance(files, dict) or not all(
                isinstance(k, str) and "/" not in k and isinstance(v, str) for k, v in files.items()):
            raise ValueError(f"--auth {spec}: not a credentials hand-over")
        secrets_ = Secrets(files=files)
    else:
        secrets_ = Secrets(root=Path(spec))
    _OPENED[spec] = secrets_
    return secrets_


def make_secrets(robots: int, *, tls: bool = False) -> Secrets:
    """Fresh random credentials for a run, in memory (:func:`write_secrets` writes the same to a directory)."""
    names = users(robots)
    pw = {u: secrets.token_urlsafe(24) for u in names}
    files = {f"{u}.pw": p + "\n" for u, p in pw.items()}
    files[USERS_FILE] = "".join(f"{u}:{p}\n" for u, p in pw.items())
    if tls:
        from swarm.transport.certs import issue

        ca, pairs = issue(names)
        files[CA_FILE] = ca.decode()
        for u, (key, cert) in pairs.items():
            files[f"{u}.key"], files[f"{u}.pem"] = key.decode(), cert.decode()
    return Secrets(files=files)


def handover(files: dict[str, str]) -> int:
    """An anonymous memory file holding ``files`` as JSON, positioned at its start: pass it to one child
    (``pass_fds``, ``--auth fd:N``) and close it here. Nothing reaches the disk; the memory is freed when the
    last process holding it ends."""
    fd = os.memfd_create("mazeswarm-credentials", 0)
    os.write(fd, json.dumps(files).encode())
    os.lseek(fd, 0, os.SEEK_SET)
    return fd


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
    return Secrets(root=root)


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
    return Secrets(root=dst)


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
    from swarm.flag_types import Parser, output_dir, team_size

    p = Parser(prog="python -m swarm.transport.access",
               description="Write fresh Zenoh credentials for a run (world, netem, robot-K, claimant).")
    p.add_argument("dir", type=output_dir,
                   help="directory for every password file and users.txt (world, netem, a router)")
    p.add_argument("--robots", type=team_size, required=True, help="team size: robot-0 .. robot-N-1")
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
