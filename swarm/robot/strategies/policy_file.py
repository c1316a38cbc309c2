"""Trained policies: a file of weights for a strategy's reward terms (``python -m experiments.train``).

A strategy that can be trained declares ``POLICY_WEIGHTS``, the names of float parameters that weight the
terms of its reward (each term a function of what the robot knows: its map, its teammates' messages). A policy
is a value for each of them, learned over many episodes on training mazes (the paper's Algorithm 1, "for each
episode ... update agent's policy using gradient ascent on R"); since the terms are computed from the robot's
own knowledge, not from cell ids, a policy trained on some mazes applies to any other.

The file is JSON::

    {"format": "mazeswarm-policy-1", "strategy": "commrl-v2", "weights": {"revisit": 0.21, ...},
     "training": {...how it was made...}, "sha256": "<of the canonical JSON of the other four fields>"}

A robot loads it with ``--param policy=FILE``: :func:`policy_param` checks the file when the run's
configuration is resolved (missing, not a regular file, larger than 1 MiB, not JSON, wrong format, hash
mismatch, trained for another strategy, a weight the strategy does not declare or out of its bounds: one line,
exit status 2) and the strategy reads its weights once at construction, which is the only file a strategy
reads.

A policy is bound to its content, as a maze is (``maze_id``) and a team (``team_id``): the checked value is
``/abs/path/FILE#sha256=HASH``, the absolute path plus the first 12 hex digits of the policy's ``sha256``. So
it is in the configuration's parameters, the strategy's label (``commrl-v2[policy=/abs/p.json#sha256=...]``)
and with the label in a sweep's episode keys: another policy written to the same path is another label (a
resumed sweep refuses to mix the two), and a robot refuses a file whose content is no longer the one its
configuration names.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from swarm.paths import PathError, read_bounded
from swarm.robot.strategy import Param, StrategyError

FORMAT = "mazeswarm-policy-1"
MAX_BYTES = 1 << 20
#: Between a policy's path and its content hash in the checked ``policy`` value.
BIND = "#sha256="
#: Hex digits of the content hash a checked value carries (as many as a maze or team id's).
BIND_DIGITS = 12
_HEX = frozenset("0123456789abcdef")
_MAX_FLOAT_INT = int(sys.float_info.max)
_CACHE: dict[tuple[str, int, int, int, int, str], dict[str, Any]] = {}


def digest(doc: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a policy's content (every field but ``sha256``)."""
    body = {k: doc[k] for k in ("format", "strategy", "weights", "training")}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def make(strategy_id: str, weights: Mapping[str, float], training: Mapping[str, Any]) -> dict[str, Any]:
    """A policy document (with its hash) ready for :func:`save`."""
    doc = {"format": FORMAT, "strategy": strategy_id,
           "weights": {k: float(v) for k, v in sorted(weights.items())}, "training": dict(training)}
    doc["sha256"] = digest(doc)
    return doc


def save(doc: Mapping[str, Any], path: str | Path) -> None:
    Path(path).write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")


def read(path: str | Path, strategy_id: str, declared: Mapping[str, Param]) -> dict[str, Any]:
    """The checked policy document at ``path`` for ``strategy_id``, whose weights must be ``declared`` floats.

    Raises:
        StrategyError: The file is missing, unreadable, malformed, altered, or not for this strategy.
    """
    file = Path(path)
    try:
        st = file.stat()
        key = (str(file.resolve()), st.st_ino, st.st_mtime_ns, st.st_ctime_ns, st.st_size, strategy_id)
    except OSError as e:
        raise StrategyError(f"cannot read policy file {path}: {e.strerror or e}") from None
    if key in _CACHE:
        return _CACHE[key]
    try:
        # The shared bounded reader: a FIFO is never opened (it would block), a device such as /dev/zero
        # never read without end.
        doc = json.loads(read_bounded(file, MAX_BYTES))
    except PathError as e:
        raise StrategyError(f"cannot read policy file {path}: {e.reason}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise StrategyError(f"policy file {path} is not JSON: {' '.join(str(e).split())}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise StrategyError(f"policy file {path} is not a {FORMAT} file")
    missing = [k for k in ("strategy", "weights", "training", "sha256") if k not in doc]
    if missing or not isinstance(doc["weights"], dict) or not isinstance(doc["training"], dict):
        bad = ", ".join(missing) or "weights or training"
        raise StrategyError(f"policy file {path} is malformed (missing or bad: {bad})")
    if doc["sha256"] != digest(doc):
        raise StrategyError(f"policy file {path} does not match its sha256 (edited or corrupt)")
    if doc["strategy"] != strategy_id:
        raise StrategyError(f"policy file {path} was trained for {doc['strategy']}, not {strategy_id}")
    for name, value in doc["weights"].items():
        p = declared.get(name)
        if p is None or p.type is not float:
            raise StrategyError(f"policy file {path}: {strategy_id} has no policy weight {name!r}")
        # An int too large for a float (2**1100) is no finite number either; math.isfinite would overflow.
        if type(value) not in (int, float) or type(value) is int and abs(value) > _MAX_FLOAT_INT \
                or not math.isfinite(value):
            raise StrategyError(f"policy file {path}: weight {name} is not a finite number")
        p.parse(name, float(value))  # within the parameter's bounds
    _CACHE[key] = doc
    return doc


def bound(value: str) -> tuple[str, str | None]:
    """(path, content hash or None) of a ``policy`` value: ``PATH#sha256=HASH`` (a checked value) or a bare
    path (as a user gives it)."""
    path, sep, digest_ = value.rpartition(BIND)
    if sep and len(digest_) == BIND_DIGITS and set(digest_) <= _HEX:
        return path, digest_
    return value, None


def _read_bound(value: str, strategy_id: str, declared: Mapping[str, Param]) -> tuple[str, dict[str, Any]]:
    """(path, checked document) of a ``policy`` value; a value's hash must be the file's."""
    path, want = bound(value)
    doc = read(path, strategy_id, declared)
    have = doc["sha256"][:BIND_DIGITS]
    if want is not None and want != have:
        raise StrategyError(f"policy file {path} is not the policy of this configuration (sha256 {want}): "
                            f"its content changed (now sha256 {have})")
    return path, doc


def policy_param(strategy_id: str, names: tuple[str, ...], params: Mapping[str, Param]) -> Param:
    """The ``policy`` parameter of a trainable strategy: a file path, checked, made absolute and bound to the
    policy's content hash (``/abs/path#sha256=HASH``, module docstring). A value that already carries a hash
    (a configuration's, checked again by each robot) must name a file that still holds that policy."""
    declared = {n: params[n] for n in names}

    def check(value: str) -> str:
        if not value.strip():
            raise StrategyError("empty policy file name")
        path, doc = _read_bound(value, strategy_id, declared)
        return f"{Path(path).resolve()}{BIND}{doc['sha256'][:BIND_DIGITS]}"

    return Param(str, "", f"a trained policy file (python -m experiments.train); its weights replace "
                          f"{', '.join(names)}", check=check)


def weights(path: str, strategy_id: str, names: tuple[str, ...],
            params: Mapping[str, Param]) -> dict[str, float]:
    """The weights of the policy a ``policy`` value names (checked by :func:`policy_param`; its hash, if it
    carries one, verified again)."""
    _, doc = _read_bound(path, strategy_id, {n: params[n] for n in names})
    return {k: float(v) for k, v in doc["weights"].items()}
