"""A live run watched in a real (headless) browser: Rerun's web viewer served by world, one screenshot.

Starts world (real-time clock, live viewer on loopback), netem and N robots (``--id auto``) as separate
processes, opens the URL world prints in headless Chromium (Debian's ``chromium``, driven by the PyPI package
``playwright``; no browser download), waits until the viewer shows the recording and saves a screenshot::

    apt-get install -y chromium && .venv/bin/pip install playwright
    .venv/bin/python -m experiments.viewer_screenshot --out docs/images/live-viewer.png

With the software rasterizer the viewer shows the run 15-45 s after the page opened; every wait is bounded
(``--timeout``). The processes are started and ended by pid. Zenoh and the viewer's gRPC server bind
127.0.0.1; Rerun's web-viewer HTTP server binds all interfaces (rerun-sdk 0.41 has no option for it). Exit
status 0 when the screenshot shows the rendered run, 1 otherwise (the last screenshot is saved anyway).
"""

from __future__ import annotations

import argparse
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from swarm.flag_types import Parser, int_range, non_negative, positive, probability
from swarm.transport.session import endpoint, free_port

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
# Headless Chromium with a software GL (SwiftShader): no GPU, no sandbox (root), no calls home.
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
                 "--no-first-run", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]
# Console messages that mean the viewer cannot work (a panic or trap in the wasm viewer, no WebGL, a bad
# bundle). Offline, the viewer also logs "Failed to fetch" for its own calls home (version check, analytics,
# examples): harmless, not listed.
FATAL_CONSOLE = ("panicked", "RuntimeError: unreachable", "WebGL not supported", "Failed to create",
                 "wasm validation error", "CompileError", "LinkError")


def fatal_console(text: str) -> bool:
    return any(f in text for f in FATAL_CONSOLE) or " ERROR " in f" {text}"


class Swarm:
    """world + netem + robots as child processes on loopback, ended by pid."""

    def __init__(self, out: Path) -> None:
        self.procs: list[subprocess.Popen] = []
        self.files: list = []
        self.lines: queue.Queue[str] = queue.Queue()
        self.out = out
        self.logs = out / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)

    def start(self, args: argparse.Namespace) -> None:
        out = self.out
        wport, nport = free_port(), free_port()
        self.grpc_port, self.web_port = free_port(), free_port()
        wep, nep = endpoint("127.0.0.1", wport), endpoint("127.0.0.1", nport)
        run = ["--run-id", args.run_id]
        radio = ["--loss", str(args.loss), "--seed", str(args.seed)]
        py = [sys.executable, "-m"]
        robots = ["--robots", str(args.robots)]
        self._start("world", [*py, "world", *run, "--listen", wep, "--maze", args.maze, *robots,
                              "--strategy", args.strategy, *radio, "--max-ticks", str(args.max_ticks),
                              "--clock", "realtime", "--tick-ms", str(args.tick_ms), "--out", str(out),
                              "--grpc-port", str(self.grpc_port), "--web-port", str(self.web_port),
                              "--viewer-bind", "127.0.0.1", "--viewer-host", "127.0.0.1",
                              "--linger", str(args.linger)], watch=True)
        self._start("netem", [*py, "netem", *run, "--listen", nep, "--connect", wep, *robots])
        for k in range(args.robots):
            self._start(f"robot-{k}", [*py, "swarm.robot", *run, "--id", "auto", "--connect", wep,
                                       "--connect", nep, "--strategy", args.strategy, "--idle-timeout", "60"])

    def _start(self, name: str, cmd: list[str], watch: bool = False) -> None:
        log = open(self.logs / f"{name}.log", "w")
        self.files.append(log)
        env = dict(os.environ, HOME=os.environ.get("MAZESWARM_HOME", tempfile.gettempdir()))
        if not watch:
            p = subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, env=env)
        else:
            p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 env=env)

            def pump() -> None:
                for line in p.stdout:  # type: ignore[union-attr]
                    log.write(line)
                    log.flush()
                    self.lines.put(line)

            threading.Thread(target=pump, daemon=True).start()
        self.procs.append(p)

    def wait_for_line(self, needle: str, timeout: float) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                if self.procs[0].poll() is not None:
                    break
                continue
            if needle in line:
                return line
        raise RuntimeError(f"world printed no {needle!r} within {timeout:g} s (logs: {self.logs})")

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + 10
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        for f in self.files:
            f.close()


def rendered(png: bytes, robots: int) -> tuple[bool, str]:
    """Whether a screenshot shows the viewer drawing this recording (not a loading or welcome screen).

    Looks for the recording's own colours (world.recording): the maze walls (thousands of pixels) and
    every robot's colour (its point and trail; the first ten robots, whose colours are well apart).
    Returns (verdict, a one-line description for the log).
    """
    import io

    import numpy as np
    from PIL import Image

    from world.recording import WALL_COLOR, robot_color

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)

    def near(rgb, tol: int) -> int:
        return int((np.abs(img - np.asarray(rgb[:3], dtype=np.int16)).max(axis=2) <= tol).sum())

    walls = near(WALL_COLOR, 12)
    bots = [near(robot_color(k), 24) for k in range(min(robots, 10))]
    return walls >= 5000 and min(bots) >= 20, f"wall pixels {walls}, robot pixels {bots}"


class Shot:
    """What :func:`capture` saw."""

    def __init__(self) -> None:
        self.ok = False
        self.why = "no screenshot"
        self.seconds = 0.0
        self.url = ""
        self.fatal: list[str] = []
        self.png = b""


def capture(args: argparse.Namespace, out: Path) -> Shot:
    """Runs a live swarm into ``out``, opens its viewer in headless Chromium and takes the screenshot."""
    from playwright.sync_api import sync_playwright

    shot = Shot()
    swarm = Swarm(out)
    try:
        swarm.start(args)
        shot.url = swarm.wait_for_line("live viewer: ", 60).split("live viewer: ", 1)[1].strip()
        print(f"viewer: {shot.url}", flush=True)
        with sync_playwright() as pw, open(out / "logs" / "browser-console.log", "w") as console:
            browser = pw.chromium.launch(executable_path=args.chromium, headless=True, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": args.width, "height": args.height})

                def on_console(m) -> None:
                    if m.type != "debug":  # the viewer's shader compiler logs megabytes at debug level
                        console.write(f"[{m.type}] {m.text}\n")
                    if fatal_console(m.text):
                        shot.fatal.append(m.text)

                page.on("console", on_console)
                page.on("pageerror", lambda e: shot.fatal.append(f"page error: {e}"))
                t0 = time.monotonic()
                page.goto(shot.url, wait_until="load", timeout=60_000)
                while time.monotonic() - t0 < args.viewer_timeout and not shot.fatal:
                    page.wait_for_timeout(3000)
                    shot.png = page.screenshot()
                    shot.ok, shot.why = rendered(shot.png, args.robots)
                    print(f"{time.monotonic() - t0:5.1f} s: {shot.why}", flush=True)
                    if shot.ok:
                        break
                if shot.ok and args.settle > 0:
                    page.wait_for_timeout(args.settle * 1000)
                    shot.png = page.screenshot()
                    shot.ok, shot.why = rendered(shot.png, args.robots)
                shot.seconds = time.monotonic() - t0
            finally:
                browser.close()
    finally:
        swarm.stop()
    return shot


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m experiments.viewer_screenshot", description=__doc__.split("\n")[0])
    p.add_argument("--out", default="docs/images/live-viewer.png", help="the screenshot (PNG)")
    p.add_argument("--maze", default="2013japan", help="maze of the live run (default 2013japan)")
    p.add_argument("--strategy", default="dfs", help="strategy of the live run (default dfs)")
    p.add_argument("--robots", type=int_range(1, 64), default=4, help="team size (default 4)")
    p.add_argument("--loss", type=probability, default=0.05, help="packet loss (default 0.05)")
    p.add_argument("--seed", type=int_range(0, 2**63 - 1), default=1, help="run seed (default 1)")
    p.add_argument("--tick-ms", type=positive, default=300.0, help="real-time tick length, ms (default 300)")
    p.add_argument("--max-ticks", type=int_range(1, 10**7), default=1000, help="horizon (default 1000)")
    p.add_argument("--linger", type=non_negative, default=120.0, help="seconds world keeps serving after the run")
    p.add_argument("--run-id", default="viewer-shot", help="the live run's id (default viewer-shot)")
    p.add_argument("--viewer-timeout", type=positive, default=120.0,
                   help="bound on waiting for the viewer to render, seconds (default 120)")
    p.add_argument("--settle", type=non_negative, default=8.0,
                   help="seconds to wait after the first rendered frame (the run goes on meanwhile)")
    p.add_argument("--width", type=int_range(200, 8000), default=1400, help="browser width, px (default 1400)")
    p.add_argument("--height", type=int_range(200, 8000), default=850, help="browser height, px (default 850)")
    p.add_argument("--chromium", default=CHROMIUM, help=f"the Chromium binary (default {CHROMIUM})")
    p.add_argument("--keep", metavar="DIR",
                   help="keep the run's files and logs here (default: a temporary folder)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    p = parser()
    if not Path(args.chromium).exists():
        p.error(f"no Chromium at {args.chromium} (apt-get install -y chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        p.error("the playwright package is missing (.venv/bin/pip install playwright)")
    dest = Path(args.out)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="viewer-shot-") as tmp:
        out = Path(args.keep) if args.keep else Path(tmp)
        os.environ.setdefault("MAZESWARM_HOME", str(out))  # rerun's analytics files, if any, stay here
        shot = capture(args, out)
    if shot.png:
        dest.write_bytes(shot.png)
    print(f"{'rendered' if shot.ok else 'NOT rendered'} after {shot.seconds:.0f} s ({shot.why}): {dest}")
    for line in shot.fatal:
        print(f"viewer console: {line.splitlines()[0]}", file=sys.stderr)
    return 0 if shot.ok and not shot.fatal else 1


if __name__ == "__main__":
    sys.exit(main())
