"""Zenoh session configuration: the one place that knows how processes find each other.

Topologies (README "How processes find each other"):

* **direct** (the local default): every process is a Zenoh *peer*; world listens on one endpoint, netem listens
  on another and connects to world, each robot connects to world and to netem. Every message takes exactly one
  link (no relay hop) and robots share no link with each other.
* **router**: every process is a *client* of one Zenoh router (``python -m swarm.transport.router``), for containers,
  several hosts, or several runs sharing one router.

Multicast scouting and gossip are off everywhere, so nothing needs to be installed or started by hand and two
runs on one machine (different ports, different run namespaces) never discover each other.
"""

from __future__ import annotations

import json
import os
import socket

# One Zenoh worker thread per process: its five runtime pools (app, acc, tx, rx, net) are handed over to one
# (zenoh-runtime's ``handover``), so receiving a sample and sending the reply are tasks of the same thread, not
# wake-ups of two. With 66 processes on 2 cores: about 10% less CPU a tick for the robots and netem, 6% for
# world, in most runs (docs/performance.md, "The runtime at 64 and 256 robots"); one worker thread per pool was
# itself ~5% better than Zenoh's default pools. Read when the first session opens; a user's own
# ZENOH_RUNTIME wins.
RUNTIME = ("(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), "
           "net: (handover: app))")
os.environ.setdefault("ZENOH_RUNTIME", RUNTIME)

import zenoh  # noqa: E402

DEFAULT_PORT = 7447
#: Zenoh link lease: a peer that sends nothing (not even Zenoh's keep-alives, 4 per lease) for this long is
#: declared gone and its liveliness tokens vanish. Zenoh's default is 10 s; 2 s lets world notice a hung
#: (SIGSTOPped) robot well before the 30 s lockstep tick timeout. Keep-alives come from Zenoh's own threads,
#: so a busy Python process still sends them.
DEFAULT_LEASE_MS = 2000


def free_port(host: str = "127.0.0.1") -> int:
    """Return a TCP port that is free on ``host`` right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _base(mode: str) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    # No multicast: runs must not find each other, and container networks often drop it anyway.
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false" if mode == "client" else "true")
    return conf


def router_config(listen: str, extra_listen: list[str] | None = None) -> zenoh.Config:
    """Config for the process that hosts the router (the world), listening on ``listen``."""
    conf = _base("router")
    conf.insert_json5("listen/endpoints", json.dumps([listen, *(extra_listen or [])]))
    # A router's open() otherwise waits scouting/delay (500 ms) for nothing: we have no scouting.
    conf.insert_json5("scouting/delay", "0")
    return conf


def client_config(connect: str, timeout_ms: int = 20_000) -> zenoh.Config:
    """Config for a process that connects to the router at ``connect``.

    ``connect/timeout_ms`` lets a client start before the router is up (it retries until the timeout).
    """
    conf = _base("client")
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("connect/timeout_ms", str(int(timeout_ms)))
    return conf


def peer_config(listen: list[str] | None = None, connect: list[str] | None = None,
                timeout_ms: int = 20_000) -> zenoh.Config:
    """Config for a peer that listens on ``listen`` and connects straight to ``connect``.

    Gossip is off on purpose: every process connects directly to the processes it talks to (a robot to world
    and netem), so no message takes a relay hop and robots share no link with each other.
    """
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(listen or []))
    conf.insert_json5("connect/endpoints", json.dumps(connect or []))
    if connect:
        conf.insert_json5("connect/timeout_ms", str(int(timeout_ms)))
    return conf


def session_config(mode: str, listen: list[str] | None, connect: list[str] | None) -> zenoh.Config:
    """The config for one process: ``peer`` (direct links, the local default) or ``client`` (of a router)."""
    if mode == "client":
        if not connect or len(connect) != 1:
            raise ValueError("client mode needs exactly one --connect router endpoint")
        return client_config(connect[0])
    if mode == "router":
        return router_config(listen[0], extra_listen=listen[1:]) if listen else router_config("tcp/127.0.0.1:0")
    return peer_config(listen=listen, connect=connect)


def set_lease(conf: zenoh.Config, lease_ms: int = DEFAULT_LEASE_MS) -> zenoh.Config:
    """Lower (or raise) how long a silent link lives (see DEFAULT_LEASE_MS)."""
    conf.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    return conf


def secure(conf: zenoh.Config, usrpwd: dict, acl: dict | None = None, tls: dict | None = None) -> zenoh.Config:
    """Add user-password authentication, on a listening process access control, and for ``tls/`` endpoints
    the mutual-TLS settings (all built by swarm.transport.access)."""
    conf.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
    if acl is not None:
        conf.insert_json5("access_control", json.dumps(acl))
    if tls is not None:
        conf.insert_json5("transport/link/tls", json.dumps(tls))
    return conf


def endpoint(host: str, port: int, proto: str = "tcp") -> str:
    """A Zenoh endpoint string (``tcp`` or ``tls``)."""
    return f"{proto}/{host}:{port}"
