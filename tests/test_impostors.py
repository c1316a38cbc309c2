"""Impostors: Zenoh authentication and the run's access-control list, enforced by Zenoh.

Negative checks never sleep and hope: on one Zenoh link messages arrive in the order they were sent, so an
impostor sends its forbidden messages first and then one it may send (a marker); when the marker arrives, the
forbidden ones would already have arrived had Zenoh let them through.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh

from swarm import protocol as P
from swarm.launch import run, spec_of
from swarm.sim import simulate
from swarm.transport import access
from swarm.transport.session import client_config, endpoint, free_port, peer_config, router_config, secure
from tests.conftest import REPO, children_of, cmdline, read_csv, run_auto_id_swarm, wait_until
from world.maze import load_maze

pytestmark = pytest.mark.e2e  # every test here starts real processes

WAIT = 20.0  # bound on every wait below, seconds


def _allowed(acl: dict, user: str, flow: str, message: str, key: str) -> bool:
    """Evaluate a default-deny access list the way Zenoh does for allow rules: some rule of a policy of the
    user's subject must name the flow and message, with a key expression that includes ``key``."""
    rules = {r["id"]: r for r in acl["rules"]}
    subjects = {s["id"] for s in acl["subjects"] if user in s["usernames"]}
    for pol in acl["policies"]:
        if subjects & set(pol["subjects"]):
            for rid in pol["rules"]:
                r = rules[rid]
                if flow in r["flows"] and message in r["messages"] and any(
                        zenoh.KeyExpr(e).includes(zenoh.KeyExpr(key)) for e in r["key_exprs"]):
                    return True
    return False


def test_the_access_list_gives_each_robot_only_its_own_keys():
    keys = P.Keys("r1")
    netem, world = access.acl(keys.prefix, 3, "netem"), access.acl(keys.prefix, 3, "world")
    for k in range(3):
        me = access.robot_user(k)
        for j in range(3):
            assert _allowed(netem, me, "ingress", "put", keys.out(j)) == (j == k)
            assert _allowed(world, me, "ingress", "declare_subscriber", keys.obs(j)) == (j == k)
            assert _allowed(world, me, "egress", "put", keys.obs(j)) == (j == k)
            assert _allowed(world, me, "ingress", "liveliness_token", keys.alive("robot", j)) == (j == k)
        for key in (keys.pos, keys.flush, keys.cut, keys.done, *(keys.obs(j) for j in range(3))):
            assert not _allowed(netem, me, "ingress", "put", key) and not _allowed(world, me, "ingress", "put", key)
        assert not _allowed(world, me, "ingress", "liveliness_token", keys.alive("world"))
        assert not _allowed(world, me, "ingress", "declare_queryable", keys.claim)
    assert not _allowed(netem, access.CLAIMANT, "ingress", "put", keys.out(0))
    assert _allowed(world, access.CLAIMANT, "ingress", "query", keys.claim)
    assert _allowed(world, "netem", "ingress", "put", keys.flush) and _allowed(world, "netem", "egress", "put", keys.pos)
    # Another run's keys are out of bounds for everyone, infrastructure included.
    assert not _allowed(world, "netem", "ingress", "put", P.Keys("r2").flush)
    with pytest.raises(ValueError):
        access.acl(keys.prefix, 3, "robot")


@pytest.fixture
def guarded(tmp_path):
    """A real Zenoh router enforcing the run ACL (as ``python -m swarm.transport.router --auth`` does), an
    infrastructure client (``world``) and a robot-1 client. Yields (open_as, world, robot1, inbox)."""
    creds = access.write_secrets(tmp_path / "keys", 3)
    ep = endpoint("127.0.0.1", free_port())
    rconf = router_config(ep)
    secure(rconf, {"dictionary_file": str(creds.users_file)}, access.acl(f"{P.ROOT}/*", 3, "router"))
    sessions = []

    def open_as(user: str | None, password: str | None = None, timeout_ms: int = 20_000) -> zenoh.Session:
        conf = client_config(ep, timeout_ms=timeout_ms)
        if user is not None:
            secure(conf, access.usrpwd(user, password or creds.password(user)))
        s = zenoh.open(conf)
        sessions.append(s)
        return s

    router = zenoh.open(rconf)
    try:
        yield open_as, creds
    finally:
        for s in reversed(sessions):
            s.close()
        router.close()


class Inbox:
    """Samples received per key, with a condition to wait on (bounded)."""

    def __init__(self) -> None:
        self.got: list[tuple[str, bytes]] = []
        self.cond = threading.Condition()

    @classmethod
    def on(cls, session: zenoh.Session, key: str) -> "Inbox":
        """A new inbox subscribed to ``key`` on ``session``."""
        inbox = cls()
        session.declare_subscriber(key, inbox)
        return inbox

    def __call__(self, sample: zenoh.Sample) -> None:
        with self.cond:
            self.got.append((str(sample.key_expr), sample.payload.to_bytes()))
            self.cond.notify_all()

    def wait_key(self, key: str) -> list[str]:
        with self.cond:
            assert self.cond.wait_for(lambda: any(k == key for k, _ in self.got), WAIT), f"{key} never arrived"
            return [k for k, _ in self.got]


def _matched(pub: zenoh.Publisher) -> None:
    assert wait_until(lambda: pub.matching_status.matching, WAIT), f"{pub.key_expr} never matched"


def test_a_robot_cannot_publish_as_another_or_into_another_robots_inbox(guarded):
    open_as, _ = guarded
    keys = P.Keys("r1")
    netem = open_as("netem")
    to_netem = Inbox.on(netem, keys.out_all)
    robot1 = open_as("robot-1")
    inbox1 = Inbox.on(robot1, keys.obs(1))
    world = open_as("world")
    w_obs1 = world.declare_publisher(keys.obs(1))
    _matched(w_obs1)

    impostor = open_as("robot-2")  # a real robot's credentials, used to speak for robot 1
    forged_out = impostor.declare_publisher(keys.out(1))
    forged_obs = impostor.declare_publisher(keys.obs(1))
    own_out = impostor.declare_publisher(keys.out(2))
    _matched(own_out)
    forged_out.put(P.encode_batch(0, 1, [(P.BROADCAST, b"lie")], 1))
    forged_obs.put(b"forged inbox")
    own_out.put(P.encode_batch(0, 2, [], 0))  # the marker: robot 2 may send its own batch
    assert to_netem.wait_key(keys.out(2)) == [keys.out(2)]  # out/1 from robot 2 never reached netem
    w_obs1.put(b"real observation")  # world's obs/1 reaches robot 1; the forged one never did
    inbox1.wait_key(keys.obs(1))
    assert [p for _, p in inbox1.got] == [b"real observation"]


def test_a_robot_cannot_eavesdrop_on_another_or_fake_its_presence(guarded):
    open_as, _ = guarded
    keys = P.Keys("r1")
    world = open_as("world")
    seen = Inbox()
    world.liveliness().declare_subscriber(keys.alive_all, seen)
    impostor = open_as("robot-2")
    spy = Inbox()
    impostor.declare_subscriber(keys.obs(1), spy)  # denied: robot 2 may subscribe to obs/2 only
    impostor.declare_subscriber(keys.obs(2), spy)
    impostor.liveliness().declare_token(keys.alive("robot", 1))  # denied: not its own presence
    impostor.liveliness().declare_token(keys.alive("robot", 2))
    assert set(seen.wait_key(keys.alive("robot", 2))) == {keys.alive("robot", 2)}
    pubs = [world.declare_publisher(keys.obs(k)) for k in (1, 2)]
    _matched(pubs[1])
    assert not pubs[0].matching_status.matching  # nobody may receive obs/1: its only subscriber was refused
    pubs[0].put(b"for robot 1")
    pubs[1].put(b"for robot 2")
    assert spy.wait_key(keys.obs(2)) == [keys.obs(2)]


def test_a_process_without_valid_credentials_gets_no_link(guarded):
    open_as, _ = guarded
    keys = P.Keys("r1")
    netem = open_as("netem")
    to_netem = Inbox.on(netem, keys.out_all)
    for user, password in ((None, None), ("robot-1", "not-the-password"), ("nobody", "x")):
        try:
            s = open_as(user, password, timeout_ms=1500)
        except zenoh.ZError:
            continue  # refused outright
        assert s.info.routers_zid() == [] and s.info.peers_zid() == []
        pub = s.declare_publisher(keys.out(1))
        assert not pub.matching_status.matching
        pub.put(P.encode_batch(0, 1, [], 0))
    marker = open_as("robot-1").declare_publisher(keys.out(1))
    _matched(marker)
    marker.put(b"marker")
    to_netem.wait_key(keys.out(1))
    assert [p for _, p in to_netem.got] == [b"marker"]


def test_a_claimant_may_only_ask_for_an_id(guarded):
    open_as, _ = guarded
    keys = P.Keys("r1")
    world = open_as("world")
    asked = threading.Event()
    world.declare_queryable(keys.claim, lambda q: (q.reply(keys.claim, P.encode_claim(0, "pw")), asked.set()))
    to_world = Inbox.on(world, f"{keys.prefix}/**")
    claimant = open_as(access.CLAIMANT)
    for key in (keys.out(0), keys.obs(0), keys.flush, keys.pos):
        claimant.put(key, b"forged")
    replies = list(claimant.get(keys.claim, timeout=WAIT))
    assert [P.decode_claim(r.ok.payload.to_bytes()) for r in replies] == [P.Claim(0, "pw")] and asked.is_set()
    assert to_world.got == []  # the puts went first on the same link and were refused


# ------------------------------------------------------------------------------------ impostors in a real run

def _impostor(keys: P.Keys, conf: zenoh.Config, stop: threading.Event, forged: list[int], errors: list) -> None:
    """Robot 2's credentials, used to forge robot 1's batch and inbox each tick and robot 3's presence."""
    try:
        with zenoh.open(conf) as s:
            pubs = {"out1": s.declare_publisher(keys.out(1)), "out0": s.declare_publisher(keys.out(0)),
                    "obs1": s.declare_publisher(keys.obs(1)), "pos": s.declare_publisher(keys.pos),
                    "flush": s.declare_publisher(keys.flush)}
            token = s.liveliness().declare_token(keys.alive("robot", 3))
            # Forge only once linked to netem and world (netem's subscriber of out/* is visible to robots).
            linked = threading.Event()

            def on_obs(sample: zenoh.Sample) -> None:
                if not linked.is_set():
                    if not pubs["out1"].matching_status.matching:
                        return
                    linked.set()
                try:
                    obs, _ = P.decode_obs(sample.payload.to_bytes())
                except P.ProtocolError:
                    return
                t = obs.t  # the real tick, learned from robot 2's own (legitimate) observation
                pubs["out1"].put(P.encode_batch(t, 1, [(P.BROADCAST, b"\x00" * 15)], 2))
                pubs["out0"].put(P.encode_batch(t, 0, [], 3))
                fake = P.Observation(t=t, robot=1, x=0, y=0, walls=15, width=16, height=16, n_robots=4)
                pubs["obs1"].put(P.encode_obs(fake, P.encode_deliveries([(0, b"lies")])))
                pubs["pos"].put(P.encode_pos(t, {0: (0, 0)}))
                forged.append(t)
                if len(forged) == 20:
                    token.undeclare()  # had Zenoh accepted the token, world would now drop robot 3

            s.declare_subscriber(keys.obs(2), on_obs)
            stop.wait(120)
    except BaseException as e:  # reported by the test
        errors.append(e)


def _endpoints_of_run(timeout: float = WAIT) -> tuple[str, str]:
    """The listen endpoints of the world and netem this test process's launcher started."""
    def find():
        eps = {}
        for pid in children_of(os.getpid()):
            c = cmdline(pid)
            role = "world" if "world" in c[1:3] else "netem" if "netem" in c[1:3] else None
            if role and "--listen" in c:
                eps[role] = c[c.index("--listen") + 1]
        return eps if len(eps) == 2 else None

    eps = wait_until(find, timeout)
    assert eps, "world and netem never started"
    return eps["world"], eps["netem"]


CFG = dict(maze="2013japan", loss=0.05, seed=3, max_ticks=1500)


def _run_with_impostor(tmp_path: Path, topology: str, creds: access.Secrets | None):
    """One real run (``CFG``, all ticks) with the impostor in it, holding robot 2's credentials when ``creds``
    is given (auth on) and none otherwise; topology ``direct``, ``direct-tls`` or ``router``.
    Returns (summary, ticks forged, trajectories, simulated run)."""
    run_id = f"imp-{topology}-{'auth' if creds else 'open'}"
    spec = spec_of(tmp_path / "run", strategy="dfs", record=False, run_id=run_id, stop_on_coverage=False,
                   timeout=120, auth=creds is not None, auth_dir=str(creds.root) if creds else None,
                   tls=topology == "direct-tls", **CFG)
    router = None
    if topology == "router":
        ep = endpoint("127.0.0.1", free_port())
        auth = ["--auth", str(creds.root), "--robots", "4"] if creds else []
        router = subprocess.Popen([sys.executable, "-m", "swarm.transport.router", "--listen", ep, *auth], cwd=REPO,
                                  stderr=subprocess.PIPE, text=True)
        assert "listening" in router.stderr.readline()
        spec = dataclasses.replace(spec, router=ep)
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(s=run(spec)))
    stop, forged, errors = threading.Event(), [], []
    imp = None
    try:
        runner.start()
        conf = client_config(ep) if topology == "router" else peer_config(connect=list(_endpoints_of_run()))
        if creds is not None:
            tls = access.tls_link(creds.ca(), *creds.key_pair("robot-2")) if topology == "direct-tls" else None
            secure(conf, access.usrpwd("robot-2", creds.password("robot-2")), tls=tls)
        imp = threading.Thread(target=_impostor, args=(P.Keys(run_id), conf, stop, forged, errors))
        imp.start()
        runner.join(timeout=150)
    finally:
        stop.set()
        if imp is not None:
            imp.join(timeout=30)
        if router is not None:
            router.send_signal(signal.SIGTERM)
            router.wait(timeout=10)
    assert not errors and "s" in result, (errors, result)
    traj = [(int(r["tick"]), int(r["robot"]), int(r["x"]), int(r["y"])) for r in
            read_csv(tmp_path / "run" / "trajectories.csv")]
    sim = simulate(load_maze(CFG["maze"]), "dfs", loss=CFG["loss"], seed=CFG["seed"], max_ticks=CFG["max_ticks"],
                   stop_on_coverage=False)
    return result["s"], len(forged), traj, sim


@pytest.mark.parametrize("topology", ["direct", "direct-tls", "router"])
def test_an_impostor_robot_changes_nothing_in_a_run(tmp_path, topology):
    """A process holding robot 2's credentials forges robot 1's batch (with the right tick) and inbox, a
    pos for netem, and robot 3's presence, every tick: the run equals the simulator bit for bit and world and
    netem never even saw the forgeries (Zenoh refused them; their own impostor counters stay at 0)."""
    creds = access.write_secrets(tmp_path / "keys", 4, tls=topology == "direct-tls")
    s, forged, traj, sim = _run_with_impostor(tmp_path, topology, creds)
    assert forged >= 50, f"the impostor forged only {forged} ticks: it was not really in the run"
    rows = read_csv(tmp_path / "run" / "metrics.csv")
    assert [(int(r["tick"]), r["coverage"]) for r in rows] == [(r["tick"], repr(r["coverage"])) for r in sim.rows]
    assert traj == sim.trajectories
    assert s["failed"] == {} and s["ticks"] == CFG["max_ticks"]
    assert s["world_dropped"] == {"bad": 0, "stale": 0, "impostor": 0}
    assert s["netem_dropped"] == {"bad": 0, "stale": 0, "impostor": 0}
    logs = [(tmp_path / "run" / "logs" / f"robot-{k}.log").read_text() for k in range(4)]
    assert all("dropped {'bad': 0, 'stale': 0}, rejected radio messages 0" in log for log in logs), logs


@pytest.mark.parametrize("topology", ["direct", "router"])
def test_without_authentication_the_same_impostor_is_seen(tmp_path, topology):
    """The control for the test above: with auth off, the forged messages reach world and netem (counted, or
    taken for robot 1's batch or netem's pos, which changes the run), so that test can fail."""
    s, forged, traj, sim = _run_with_impostor(tmp_path, topology, None)
    assert forged >= 50
    counted = sum(s["netem_dropped"].values()) + sum(s["world_dropped"].values())
    assert counted > 0 or traj != sim.trajectories or s["failed"]
    if counted:  # what was counted makes the run say its results are suspect
        assert "something outside the run spoke on its keys" in s["suspect"], s


def test_the_launcher_hands_each_process_its_credentials_on_a_descriptor_and_writes_none(tmp_path, monkeypatch):
    """Fresh credentials per run, never on disk: each process gets ``--auth fd:N``, an anonymous memory file
    it reads once at start and closes; only world and netem, which accept links, keep the users file, also as
    anonymous memory. No temporary folder holds a secret at any time."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    spec = spec_of(tmp_path / "run", maze="2012japan-ef", strategy="dfs", record=False, max_ticks=2000,
                   stop_on_coverage=False, timeout=120)
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(s=run(spec)))
    runner.start()
    try:
        def ticking():
            kids = children_of(os.getpid())
            m = tmp_path / "run" / "metrics.csv"
            return kids if len(kids) == 6 and m.exists() and len(m.read_text().splitlines()) > 50 else None

        kids = wait_until(ticking, WAIT)
        assert kids, "the run's six processes never all started ticking"
        for pid in kids:
            c = cmdline(pid)
            auth = c[c.index("--auth") + 1]
            assert auth.startswith("fd:"), c
            links = {os.readlink(f) for f in Path(f"/proc/{pid}/fd").iterdir() if os.path.islink(f)}
            assert not any("mazeswarm-credentials" in ln for ln in links), (c, links)  # read and closed
            keeps_users = any("mazeswarm-users.txt" in ln and ln.startswith("/memfd:") for ln in links)
            assert keeps_users == (c[c.index("-m") + 1] in ("world", "netem")), (c, links)
        assert list(tmp.iterdir()) == []
    finally:
        runner.join(timeout=150)
    assert result["s"]["ticks"] == 2000 and "suspect" not in result["s"]
    assert list(tmp.iterdir()) == []


def test_each_process_is_handed_only_what_it_needs():
    from swarm.launch.supervisor import credentials_for

    creds = access.make_secrets(3, tls=True)
    robot = credentials_for(creds, "robot 2")
    assert sorted(robot) == ["ca.pem", "robot-2.key", "robot-2.pem", "robot-2.pw"]
    assert sorted(credentials_for(creds, "world")) == ["ca.pem", "users.txt", "world.key", "world.pem", "world.pw"]
    opened = access.open_secrets(f"fd:{access.handover(robot)}")
    assert opened.password("robot-2") == robot["robot-2.pw"].strip()
    with pytest.raises(ValueError, match="no password for 'robot-1'"):
        opened.password("robot-1")


# ------------------------------------------------------------------------------------------- mutual TLS links

def test_a_tls_endpoint_admits_only_certificates_of_the_run(tmp_path):
    """A router on a tls/ endpoint with the run's certificates: a robot with its certificate gets through; a
    plain-TCP client, a client without a certificate and one with a certificate from another CA get no link."""
    creds = access.write_secrets(tmp_path / "keys", 2, tls=True)
    stranger = access.write_secrets(tmp_path / "other", 2, tls=True)  # same names, another CA
    port = free_port()
    ep = endpoint("127.0.0.1", port, "tls")
    rconf = router_config(ep)
    secure(rconf, {"dictionary_file": str(creds.users_file)},
           access.acl(f"{P.ROOT}/*", 2, "router", by="cert_common_names"),
           access.tls_link(creds.ca(), *creds.key_pair(access.ROUTER)))
    keys = P.Keys("r1")
    sessions = []

    def client(connect: str, pw_from: access.Secrets, tls_from: access.Secrets | None, user: str, timeout_ms=20_000):
        conf = client_config(connect, timeout_ms=timeout_ms)
        link = access.tls_link(tls_from.ca(), *tls_from.key_pair(user)) if tls_from else None
        secure(conf, access.usrpwd(user, pw_from.password(user)), tls=link)
        try:
            s = zenoh.open(conf)
        except zenoh.ZError:
            return None  # refused outright
        sessions.append(s)
        return s

    router = zenoh.open(rconf)
    try:
        netem = client(ep, creds, creds, "netem")
        to_netem = Inbox.on(netem, keys.out_all)
        refused = [client(endpoint("127.0.0.1", port), creds, None, "robot-1", 1500),
                   client(ep, creds, None, "robot-1", 1500),
                   client(ep, creds, stranger, "robot-1", 1500)]
        for s in refused:
            if s is not None:
                assert s.info.routers_zid() == []
                s.put(keys.out(1), b"refused")
        robot1 = client(ep, creds, creds, "robot-1")
        pub = robot1.declare_publisher(keys.out(1))
        _matched(pub)
        pub.put(b"marker")
        to_netem.wait_key(keys.out(1))
        assert [p for _, p in to_netem.got] == [b"marker"]
    finally:
        for s in reversed(sessions):
            s.close()
        router.close()


def test_auto_id_robots_get_their_certificates_from_world_over_tls(tmp_path):
    """compose's setup: world and netem hold every credential, the robots only the claimant's; over tls/
    links each robot claims an id, receives that robot's password, key and certificate, and the run completes."""
    creds = access.write_secrets(tmp_path / "infra", 3, tls=True)
    robots_dir = access.export(creds, tmp_path / "robots", [access.CLAIMANT])
    assert sorted(f.name for f in robots_dir.root.iterdir()) == ["ca.pem", "claimant.key", "claimant.pem",
                                                               "claimant.pw"]
    codes, errs = run_auto_id_swarm(tmp_path / "out", "autotls", proto="tls", infra_args=["--auth", str(creds.root)],
                                    robot_args=["--auth", str(robots_dir.root)])
    assert codes == [0] * 5, errs
    assert all("claimed its id and credentials from world" in e for e in errs[2:]), errs
    ids = sorted(int(e.split("[robot ")[1].split("]")[0]) for e in errs[2:])
    assert ids == [0, 1, 2]
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["end"] == "coverage" and s["failed"] == {}
