"""A Zenoh session close that times out (Zenoh's own 10 s bound, passed with hundreds of links on loaded cores)
passes only once the run's files are complete and checked (swarm.transport.runtime.open_session,
world.artifacts.incomplete); before that, or with any other error, it is the process's error."""

from __future__ import annotations

import json

import pytest
import zenoh

from swarm.transport import runtime
from swarm.transport.runtime import Fatal, open_session
from world.artifacts import RECORDING, RunFiles, incomplete


class FakeSession:
    def __init__(self, error: Exception | None) -> None:
        self.error, self.closed = error, 0

    def close(self) -> None:
        self.closed += 1
        if self.error is not None:
            raise self.error


@pytest.fixture
def session_that_fails_to_close(monkeypatch):
    made = []

    def make(error):
        def fake_open(conf):
            made.append(FakeSession(error))
            return made[-1]

        monkeypatch.setattr(runtime.zenoh, "open", fake_open)
        return made

    return make


TIMEOUT = zenoh.ZError("close operation timed out")


def test_a_close_that_times_out_after_complete_files_passes(session_that_fails_to_close, capsys):
    made = session_that_fails_to_close(TIMEOUT)
    with open_session(None, "world", lambda: None) as s:
        assert s is made[0]
    assert made[0].closed == 1
    assert "closing the Zenoh session timed out" in capsys.readouterr().err


def test_a_close_that_times_out_before_the_files_are_complete_fails(session_that_fails_to_close):
    session_that_fails_to_close(TIMEOUT)
    with pytest.raises(Fatal, match="not complete: metrics.csv has 3 rows"):
        with open_session(None, "world", lambda: "metrics.csv has 3 rows, the summary 9 ticks"):
            pass


def test_without_a_check_or_for_another_error_the_close_fails(session_that_fails_to_close):
    session_that_fails_to_close(TIMEOUT)
    with pytest.raises(zenoh.ZError):
        with open_session(None, "robot 3"):
            pass
    session_that_fails_to_close(zenoh.ZError("session already closed"))
    with pytest.raises(zenoh.ZError, match="already closed"):
        with open_session(None, "world", lambda: None):
            pass


def test_the_bodys_error_wins_over_the_close(session_that_fails_to_close, capsys):
    made = session_that_fails_to_close(TIMEOUT)
    with pytest.raises(Fatal, match="tick 1 stalled"):
        with open_session(None, "world", lambda: None):
            raise Fatal("tick 1 stalled")
    assert made[0].closed == 1
    assert "also failed" in capsys.readouterr().err


def _episode(out, ticks: int, record: bool = False, error: str | None = None):
    files = RunFiles(out, ("tick", "coverage"))
    files.config({"robots": 2})
    for t in range(ticks + 1):
        files.tick({"tick": t, "coverage": 0.5}, {0: (0, 0), 1: (1, 0)})
    summary = {"ticks": ticks, **({"error": error} if error else {})}
    files.summary(summary)
    files.close()
    if record:
        (out / RECORDING).write_bytes(b"rrd")
    return out


def test_complete_files_are_recognised(tmp_path):
    assert incomplete(_episode(tmp_path / "a", 5), record=False) is None
    assert incomplete(_episode(tmp_path / "b", 5, record=True), record=True) is None


def test_incomplete_files_are_named(tmp_path):
    out = _episode(tmp_path / "a", 5)
    assert incomplete(out, record=True) == f"{RECORDING} is missing"
    lines = (out / "metrics.csv").read_text().splitlines(keepends=True)
    (out / "metrics.csv").write_text("".join(lines[:-1]))  # the last tick's row lost
    assert incomplete(out, record=False) == "metrics.csv has 5 rows, the summary 5 ticks"
    (out / "summary.json").write_text('{"ticks": 5')  # cut off
    assert incomplete(out, record=False).startswith("JSONDecodeError")
    (out / "summary.json").unlink()
    assert incomplete(out, record=False).startswith("FileNotFoundError")
    failed = _episode(tmp_path / "b", 5, error="robot 3 stopped answering")
    assert incomplete(failed, record=False) == "the episode failed"
    (failed / "summary.json").write_text(json.dumps([1, 2]))
    assert incomplete(failed, record=False) == "summary.json is not a JSON object"
