"""Zenoh session configuration: the one place that knows how processes find each other.

Topology (see README "How processes find each other"): the world process hosts a Zenoh *router* that listens
on one explicit TCP endpoint; netem and every robot open *client* sessions that connect to it. Multicast
scouting is off everywhere, so nothing needs to be installed or started by hand and two runs on one machine
(different ports, different run namespaces) never discover each other.
"""

from __future__ import annotations

import json
import socket

import zenoh

DEFAULT_PORT = 7447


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


def endpoint(host: str, port: int) -> str:
    """A Zenoh TCP endpoint string."""
    return f"tcp/{host}:{port}"
