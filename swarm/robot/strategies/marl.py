"""``marl-v1``: a neural policy trained with stable-baselines3 PPO (``python -m experiments.train_marl``).

The robot's side is :class:`~swarm.robot.policy.PolicyStrategy`'s (its memory, its one ``[x, y, walls]``
broadcast per tick, 4 bytes), so a policy trained in ``swarm.env`` sends the same bytes here. Each tick it
computes the window observation of its own knowledge (swarm.robot.window, the function the env's
``obs="window"`` applies), runs the policy network on it on the CPU and takes the allowed move of highest
logit (``act=greedy``; ties to the lowest move number) or, by default (``act=sample``), draws it from the
policy's distribution with a uniform from the robot's own seeded stream (the greedy policy gets trapped in
loops a sampled one walks out of; docs/marl.md). PyTorch is imported by this strategy only, when a robot builds
its network; checking a policy file needs numpy alone.

**Policy file** (``--param policy=FILE``, ``.npz``, written by :func:`save`): numpy arrays only, read with
``allow_pickle=False`` (no pickled objects), a JSON ``header`` naming the format, the strategy, the
observation layout and size, the input order, the hidden layers, the maze size it was trained on and how it
was trained, and the weights ``w0, b0, w1, b1, w2, b2`` of a tanh MLP (inputs: the action mask then the
observation, as SB3's ``MultiInputPolicy`` concatenates a Dict observation's sorted keys; outputs: one logit
per move). A policy is bound to its content as swarm.robot.strategies.policy_file binds one: the checked value
is ``/abs/path#sha256=HASH`` (the first 12 hex digits of the file's SHA-256), so a configuration names one
policy and a robot refuses a file whose content changed since. A missing, oversized, corrupt or truncated
file, a file that is not a marl-v1 policy, one made for another observation layout or size, weights of the
wrong shapes or not finite, or a policy trained on another maze size is one line and exit status 2 when the
run's configuration is resolved, before anything starts.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from swarm.grid import STAY
from swarm.paths import PathError, read_bounded
from swarm.robot.policy import N_MOVES, PolicyStrategy
from swarm.robot.strategy import COMM, Param, StrategyError
from swarm.robot.window import LAYOUT, OBS_SIZE, window_observation

FORMAT = "mazeswarm-marl-policy-1"
STRATEGY_ID = "marl-v1"
#: Inputs of the network, in order (SB3's CombinedExtractor: the Dict observation's keys, sorted).
INPUTS = ("action_mask", "observation")
IN_SIZE = N_MOVES + OBS_SIZE
WEIGHTS = ("w0", "b0", "w1", "b1", "w2", "b2")
MAX_BYTES = 16 << 20
_MAX_UNPACKED = 64 << 20
BIND = "#sha256="
BIND_DIGITS = 12
_HEX = frozenset("0123456789abcdef")
_CACHE: dict[tuple[str, str], dict[str, Any]] = {}


def save(path: str | Path, weights: dict[str, np.ndarray], maze_size: tuple[int, int],
         training: dict[str, Any]) -> str:
    """Write a policy file; returns its SHA-256. ``weights``: ``w0 .. b2`` (float32, torch's Linear layout:
    weight ``(out, in)``)."""
    hidden = [int(weights["w0"].shape[0]), int(weights["w1"].shape[0])]
    header = {"format": FORMAT, "strategy": STRATEGY_ID, "obs": LAYOUT, "obs_size": OBS_SIZE,
              "inputs": list(INPUTS), "hidden": hidden, "activation": "tanh",
              "maze_size": [int(maze_size[0]), int(maze_size[1])], "training": training}
    buf = io.BytesIO()
    np.savez(buf, header=np.array(json.dumps(header, sort_keys=True)),
             **{k: np.ascontiguousarray(weights[k], dtype=np.float32) for k in WEIGHTS})
    data = buf.getvalue()
    Path(path).write_bytes(data)
    return hashlib.sha256(data).hexdigest()


def read(path: str | Path) -> dict[str, Any]:
    """The checked policy at ``path``: ``{"header": dict, "weights": {name: float32 array}, "sha256": str}``.

    Raises:
        StrategyError: One line: the file is missing, unreadable, too large, corrupt, not a policy of this
            strategy, or made for another observation.
    """
    try:
        data = read_bounded(path, MAX_BYTES)
    except PathError as e:
        raise StrategyError(f"cannot read policy file {path}: {e.reason}") from None
    sha = hashlib.sha256(data).hexdigest()
    key = (str(Path(path).resolve()), sha)
    if key in _CACHE:
        return _CACHE[key]
    policy = _parse(path, data)
    policy["sha256"] = sha
    _CACHE[key] = policy
    return policy


def _parse(path: str | Path, data: bytes) -> dict[str, Any]:
    not_policy = (f"policy file {path} is not a {STRATEGY_ID} policy (a .npz of python -m "
                  f"experiments.train_marl)")
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            if sum(i.file_size for i in z.infolist()) > _MAX_UNPACKED:
                raise StrategyError(f"policy file {path} unpacks to more than {_MAX_UNPACKED >> 20} MiB")
        # A corrupt or truncated archive fails here, as does a member that is a pickled object.
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError, NotImplementedError) as e:
        raise StrategyError(f"{not_policy}: {type(e).__name__}: {' '.join(str(e).split())}"[:300]) from None
    if set(arrays) != {"header", *WEIGHTS}:
        raise StrategyError(f"{not_policy}: its arrays are {', '.join(sorted(arrays)) or 'none'}")
    head = arrays["header"]
    try:
        if head.dtype.kind != "U" or head.shape != ():
            raise ValueError
        header = json.loads(str(head[()]))
    except (ValueError, RecursionError):
        raise StrategyError(f"{not_policy}: its header is not JSON text") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise StrategyError(f"{not_policy}: format is not {FORMAT}")
    if header.get("strategy") != STRATEGY_ID:
        raise StrategyError(f"policy file {path} is for {header.get('strategy')!r}, not {STRATEGY_ID}")
    if (header.get("obs"), header.get("obs_size"), header.get("inputs")) != (LAYOUT, OBS_SIZE, list(INPUTS)):
        raise StrategyError(f"policy file {path} was trained on observation {header.get('obs')!r} of size "
                            f"{header.get('obs_size')!r}; this marl-v1 computes {LAYOUT} of size {OBS_SIZE}")
    size = header.get("maze_size")
    if not (isinstance(size, list) and len(size) == 2 and all(type(v) is int and v > 0 for v in size)):
        raise StrategyError(f"policy file {path}: maze_size is not [width, height]")
    weights = {k: arrays[k] for k in WEIGHTS}
    h0, h1 = weights["w0"].shape[0] if weights["w0"].ndim == 2 else -1, \
        weights["w1"].shape[0] if weights["w1"].ndim == 2 else -1
    want = {"w0": (h0, IN_SIZE), "b0": (h0,), "w1": (h1, h0), "b1": (h1,), "w2": (N_MOVES, h1),
            "b2": (N_MOVES,)}
    for k, shape in want.items():
        a = weights[k]
        if a.dtype != np.float32 or a.shape != shape or min(shape) < 1:
            raise StrategyError(f"policy file {path}: {k} is {a.dtype} {a.shape}, expected float32 {shape} "
                                f"(input {IN_SIZE} = action mask {N_MOVES} + observation {OBS_SIZE})")
        if not np.isfinite(a).all():
            raise StrategyError(f"policy file {path}: {k} is not finite")
    if header.get("hidden") != [h0, h1] or header.get("activation") != "tanh":
        raise StrategyError(f"policy file {path}: the header's hidden layers {header.get('hidden')!r} or "
                            f"activation do not match its weights")
    return {"header": header, "weights": weights}


def bound(value: str) -> tuple[str, str | None]:
    """(path, content hash or None) of a ``policy`` value (``PATH#sha256=HASH`` or a bare path)."""
    path, sep, digest = value.rpartition(BIND)
    if sep and len(digest) == BIND_DIGITS and set(digest) <= _HEX:
        return path, digest
    return value, None


def read_bound(value: str) -> tuple[str, dict[str, Any]]:
    """(path, checked policy) of a ``policy`` value; a value's hash must be the file's."""
    path, want = bound(value)
    policy = read(path)
    have = policy["sha256"][:BIND_DIGITS]
    if want is not None and want != have:
        raise StrategyError(f"policy file {path} is not the policy of this configuration (sha256 {want}): "
                            f"its content changed (now sha256 {have})")
    return path, policy


def _check_policy(value: str) -> str:
    if not value.strip():
        raise StrategyError("empty policy file name")
    path, policy = read_bound(value)
    return f"{Path(path).resolve()}{BIND}{policy['sha256'][:BIND_DIGITS]}"


class Network:
    """The policy's MLP in torch, on the CPU, one thread (the same logits in every process)."""

    def __init__(self, weights: dict[str, np.ndarray]) -> None:
        import torch

        torch.set_num_threads(1)
        self.torch = torch
        self.layers = [(torch.from_numpy(weights[f"w{i}"].copy()), torch.from_numpy(weights[f"b{i}"].copy()))
                       for i in range(3)]

    def logits(self, mask: np.ndarray, obs: np.ndarray) -> np.ndarray:
        torch = self.torch
        x = torch.from_numpy(np.concatenate([mask.astype(np.float32), obs]))
        with torch.inference_mode():
            for i, (w, b) in enumerate(self.layers):
                x = torch.nn.functional.linear(x, w, b)
                if i < 2:
                    x = torch.tanh(x)
        return x.numpy()


class Marl(PolicyStrategy):
    """A policy network over the window observation of the robot's own knowledge (module docstring)."""

    id = STRATEGY_ID
    PARAMS = {"policy": Param(str, "", "a policy file of python -m experiments.train_marl (.npz); required",
                              check=_check_policy),
              "act": Param(str, "sample", "sample: draw the move from the policy's distribution with the "
                                          "robot's own seeded uniform (the STAY row's dice); greedy: the "
                                          "allowed move of highest logit", choices=("sample", "greedy")),
              **COMM}

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        value = self.params["policy"]
        if not value:
            raise StrategyError(_NEEDS_POLICY)
        _, policy = read_bound(value)
        _check_size(value, policy, self.map.width, self.map.height)
        self.net = Network(policy["weights"])

    @classmethod
    def check_maze(cls, params: dict[str, Any], width: int, height: int) -> None:
        value = params.get("policy", "")
        if not value:
            raise StrategyError(_NEEDS_POLICY)
        _check_size(value, read_bound(value)[1], width, height)

    def choose(self, obs: dict[str, np.ndarray]) -> int:
        seen = window_observation(self, obs)
        logits = self.net.logits(seen["action_mask"], seen["observation"]).astype(np.float64)
        logits[seen["action_mask"] == 0] = -np.inf
        if self.params["act"] == "greedy":
            move = int(np.argmax(logits))
            return move if np.isfinite(logits[move]) else STAY
        # Inverse-CDF sampling with a uniform the robot drew from its own seeded stream this tick (the dice of
        # PolicyStrategy.observe): reproducible, the same in every engine, and no extra draw that would shift
        # the stream the window observation's dice come from. Masked moves have probability 0 exactly.
        p = np.exp(logits - logits.max())
        cdf = np.cumsum(p)
        return min(int(np.searchsorted(cdf, float(self.dice[STAY]) * cdf[-1], side="right")), N_MOVES - 1)


_NEEDS_POLICY = f"{STRATEGY_ID} needs --param policy=FILE (a policy of python -m experiments.train_marl)"


def _check_size(value: str, policy: dict[str, Any], width: int, height: int) -> None:
    trained = policy["header"]["maze_size"]
    if trained != [width, height]:
        raise StrategyError(f"policy file {bound(value)[0]} was trained on {trained[0]}x{trained[1]} mazes, "
                            f"not {width}x{height}")
