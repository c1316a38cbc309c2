"""One command language (swarm/flag_types.py): every ``python -m`` entry point of the project, found by walking the
sources, answers a bad flag with one line ``python -m MODULE: error: ...`` and exit status 2, and has help text
on every flag."""

from __future__ import annotations

import argparse
import importlib
import re
from pathlib import Path

import pytest

from tests.conftest import REPO

PACKAGES = ("swarm", "world", "netem", "experiments")


def entry_points() -> list[str]:
    """Every module runnable with ``python -m``: a package's ``__main__`` or a module with a main guard."""
    found = set()
    for pkg in PACKAGES:
        for path in (REPO / pkg).rglob("*.py"):
            rel = path.relative_to(REPO).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__main__":
                found.add(".".join(parts[:-1]))
            elif 'if __name__ == "__main__"' in path.read_text():
                found.add(".".join(parts))
    return sorted(found)


def _main_of(name: str):
    mod = importlib.import_module(name if not (REPO / Path(*name.split("."), "__main__.py")).exists()
                                  else f"{name}.__main__")
    main = getattr(mod, "main", None)
    assert callable(main), f"{name} has no main(argv)"
    return main


def test_the_walk_finds_the_documented_commands():
    names = entry_points()
    for expected in ("swarm.run", "swarm.robot", "world", "netem", "world.maze_cli", "swarm.conformance", "swarm.sim",
                     "experiments.loss_sweep", "experiments.report", "experiments.soak", "world.export_ns2"):
        assert expected in names, names


@pytest.mark.parametrize("name", entry_points())
def test_a_bad_flag_is_one_line_and_exit_2(name, capsys):
    with pytest.raises(SystemExit) as e:
        _main_of(name)(["--no-such-flag-anywhere"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert re.match(r"^python -m [\w.]+: error: ", err), err


class _Captured(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__()
        self.parser = parser


@pytest.mark.parametrize("name", entry_points())
def test_every_flag_has_help_text(name, monkeypatch):
    def capture(self, args=None, namespace=None):
        raise _Captured(self)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", capture)
    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", capture)
    with pytest.raises(_Captured) as e:
        _main_of(name)([])
    parser = e.value.parser
    missing = [a.option_strings or [a.dest] for a in parser._actions
               if not isinstance(a, argparse._HelpAction) and a.help != argparse.SUPPRESS and not (a.help or "").strip()]
    assert not missing, f"{name}: flags without help text: {missing}"
    assert parser.prog.startswith("python -m "), parser.prog
