"""Every command README shows in its code blocks answers ``--help``: a documented command that no longer
exists, or whose module fails to import, is caught here."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.e2e

_BLOCK = re.compile(r"```(?:bash|sh)?\n(.*?)```", re.S)
_MODULE = re.compile(r"python3? -m ([A-Za-z_][\w.]*)")
#: Modules that are tools rather than this project's commands.
_NOT_OURS = {"venv", "pytest", "pip"}


def readme_modules() -> list[str]:
    text = (REPO / "README.md").read_text()
    found: list[str] = []
    for block in _BLOCK.findall(text):
        for module in _MODULE.findall(block):
            if module not in _NOT_OURS and module not in found:
                found.append(module)
    return found


def test_readme_shows_the_main_commands():
    assert {"swarm.run", "experiments.loss_sweep", "world.maze_cli"} <= set(readme_modules())


@pytest.mark.parametrize("module", readme_modules())
def test_every_readme_command_answers_help(module):
    done = subprocess.run([sys.executable, "-m", module, "--help"], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, f"python -m {module} --help: exit {done.returncode}: {done.stderr[-400:]}"
    assert "usage" in done.stdout.lower()
