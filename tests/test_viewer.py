"""The live viewer in a real browser: world serves Rerun's web viewer, headless Chromium renders the run.

Needs Debian's ``chromium`` (``apt-get install -y chromium``) and the PyPI package ``playwright`` (no browser
download: it drives /usr/bin/chromium); skipped with the reason otherwise. About 30-60 s: the software
rasterizer takes 15-40 s to load the viewer. Everything binds 127.0.0.1 except Rerun's web-viewer HTTP server,
which rerun-sdk 0.41 always binds on all interfaces.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from experiments.viewer_screenshot import CHROMIUM, capture, parser, rendered

pytestmark = [
    pytest.mark.slow,
    pytest.mark.e2e,
    pytest.mark.skipif(not Path(CHROMIUM).exists(),
                       reason=f"no Chromium at {CHROMIUM} (apt-get install -y chromium)"),
    pytest.mark.skipif(importlib.util.find_spec("playwright") is None,
                       reason="the playwright package is missing (pip install playwright; the browser is "
                              "Debian's chromium, no `playwright install`)"),
]


def test_live_viewer_renders_the_run_in_headless_chromium(tmp_path, monkeypatch):
    monkeypatch.setenv("MAZESWARM_HOME", str(tmp_path))  # rerun's analytics files, if any
    args = parser().parse_args(["--maze", "2012japan-ef", "--tick-ms", "200", "--linger", "150",
                                "--viewer-timeout", "120", "--settle", "0", "--run-id", "viewer-test"])
    shot = capture(args, tmp_path / "run")
    if shot.fatal and all("network error" in f for f in shot.fatal):
        # Seen once under CI load: the page's first fetch of the gRPC stream failed and the viewer does not
        # retry. One fresh attempt (new run, new ports) tells a transient apart from a broken viewer.
        args.run_id = "viewer-test-2"
        shot = capture(args, tmp_path / "run2")
    run_dir = tmp_path / ("run2" if (tmp_path / "run2").exists() else "run")
    console = (run_dir / "logs" / "browser-console.log").read_text()
    assert shot.url.startswith("http://127.0.0.1:") and "rerun%2Bhttp%3A%2F%2F127.0.0.1%3A" in shot.url
    assert not shot.fatal, shot.fatal
    assert shot.ok, f"the viewer did not render the run within {args.viewer_timeout:g} s ({shot.why}); console:\n" \
                    + console[-3000:]
    (tmp_path / "viewer.png").write_bytes(shot.png)
    assert rendered(shot.png, args.robots)[0]
