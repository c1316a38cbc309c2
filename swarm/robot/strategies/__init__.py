"""Finding a strategy: built-in names, ``package.module:Class``, ``path/to/file.py:Class``, entry points.

A *strategy spec* is what a user types after ``--strategy``; :func:`load` turns it into a class:

* a built-in name or versioned id: ``dfs`` (the newest version) or ``dfs-v1``;
* ``package.module:Class``, imported;
* ``path/to/file.py:Class``, loaded from the file;
* a name registered by an installed package under the entry-point group ``mazeswarm.strategies``
  (``[project.entry-points."mazeswarm.strategies"] mine = "mypkg.mine:Mine"``).

Precedence, when a name could mean two things: classes :func:`register`-ed in this process, then the
built-ins (ids and short names), then entry points; ``module:Class`` and ``file.py:Class`` contain a colon and
so never clash with a name. An installed entry point named like a built-in (``dfs``, ``dfs-v1``) is never
loaded by that name: the name gives the built-in, with a :class:`StrategyWarning` that names the entry point's
``module:Class``, which loads it. A plug-in class (from a module, a file or an entry point) that carries a
built-in's id without being that built-in class (a copy of ``dfs.py`` that kept ``id = "dfs-v1"``) is refused,
since its results would carry the built-in's name.

The built-ins register through the same door: :data:`BUILTIN` maps their ids to ``module:Class`` strings, loaded
on first use, so importing this module loads no strategy. Every strategy class has a versioned ``id``
(``name-vN``) and declares its parameters (``Strategy.PARAMS``); :func:`label` names a strategy with the
parameters that differ from their defaults, e.g. ``commrl-v2[share_q=false]``, the name results carry.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import re
import sys
import warnings
from pathlib import Path
from typing import Any

from swarm.robot.strategy import Strategy, StrategyError, check_params

ENTRY_POINT_GROUP = "mazeswarm.strategies"
#: Built-in strategies: versioned id -> "module:Class".
BUILTIN: dict[str, str] = {
    "auction-v1": "swarm.robot.strategies.auction:Auction",
    "auction-tuned-v1": "swarm.robot.strategies.tuned:AuctionTuned",
    "commrl-v1": "swarm.robot.strategies.commrl_v1:CommRL",
    "commrl-v2": "swarm.robot.strategies.commrl:CommRL",
    "dfs-v1": "swarm.robot.strategies.dfs:DFSv1",
    "dfs-v2": "swarm.robot.strategies.dfs:DFS",
    "dfs-v3": "swarm.robot.strategies.dfs_v3:DFSv3",
    "dfs-tuned-v1": "swarm.robot.strategies.tuned:DFSTuned",
    "frontier-v1": "swarm.robot.strategies.frontier:Frontier",
    "frontier-tuned-v1": "swarm.robot.strategies.tuned:FrontierTuned",
    "idle-v1": "swarm.robot.strategy:Idle",
    "marl-v1": "swarm.robot.strategies.marl:Marl",
    "memory-greedy-v1": "swarm.robot.strategies.memory_greedy_v1:MemoryGreedy",
    "memory-greedy-v2": "swarm.robot.strategies.memory_greedy:MemoryGreedy",
    "memory-greedy-tuned-v1": "swarm.robot.strategies.tuned:MemoryGreedyTuned",
    "minpos-v1": "swarm.robot.strategies.minpos:MinPos",
    "minpos-tuned-v1": "swarm.robot.strategies.tuned:MinPosTuned",
    "nearest-v1": "swarm.robot.strategies.nearest:Nearest",
    "nearest-tuned-v1": "swarm.robot.strategies.tuned:NearestTuned",
    "reference-v1": "swarm.robot.strategies.reference:Reference",
    "utility-v1": "swarm.robot.strategies.utility:Utility",
}
_ID = re.compile(r"[a-z0-9][a-z0-9_.-]*-v[0-9]+")
class StrategyWarning(UserWarning):
    """An installed entry point that a built-in shadows (see the module docstring)."""


#: Classes registered in this process with :func:`register` (tests, notebooks).
_REGISTERED: dict[str, type[Strategy]] = {}


def register(cls: type[Strategy]) -> type[Strategy]:
    """Make a strategy class known by its id in this process (usable as a decorator).

    Only this process sees it: robot processes find a strategy by its spec (``module:Class``, a file, an entry
    point), so use one of those for real runs.
    """
    _check_class(cls, cls.__name__)
    _REGISTERED[cls.id] = cls
    return cls


def aliases() -> dict[str, str]:
    """Short name -> newest versioned id of the built-ins, e.g. {"dfs": "dfs-v2"}."""
    out: dict[str, str] = {}
    for sid in sorted([*BUILTIN, *_REGISTERED], key=lambda s: (s.rsplit("-v", 1)[0], int(s.rsplit("-v", 1)[1]))):
        out[sid.rsplit("-v", 1)[0]] = sid
    return out


def names() -> list[str]:
    """Every built-in (and registered) versioned id, for parametrised tests."""
    return sorted({*BUILTIN, *_REGISTERED})


def _check_class(obj: Any, spec: str) -> type[Strategy]:
    if not (isinstance(obj, type) and issubclass(obj, Strategy)):
        raise StrategyError(f"strategy {spec!r} is not a subclass of swarm.robot.strategy.Strategy")
    if not isinstance(getattr(obj, "id", None), str) or not _ID.fullmatch(obj.id):
        raise StrategyError(f"strategy {spec!r} has no versioned id (a class attribute like 'mine-v1')")
    if obj.id == Strategy.id:
        raise StrategyError(f"strategy {spec!r} does not set its own id")
    return obj


def _from_module(module: str, attr: str, spec: str) -> type[Strategy]:
    try:
        mod = importlib.import_module(module)
    except ImportError as e:
        raise StrategyError(f"strategy {spec!r}: cannot import {module}: {e}") from None
    except Exception as e:  # a plug-in that fails while importing: one line, not its traceback
        raise StrategyError(f"strategy {spec!r}: importing {module} failed: {type(e).__name__}: {e}") from None
    if not hasattr(mod, attr):
        raise StrategyError(f"strategy {spec!r}: module {module} has no {attr}")
    return _check_class(getattr(mod, attr), spec)


def _from_file(path: str, attr: str, spec: str) -> type[Strategy]:
    file = Path(path)
    if not file.is_file():
        raise StrategyError(f"strategy {spec!r}: {path} is not a file")
    # One module name per file content, so two processes loading the same file agree and an edited file is
    # not confused with the old one.
    digest = hashlib.sha256(file.read_bytes()).hexdigest()[:12]
    name = f"mazeswarm_plugin_{re.sub(r'[^A-Za-z0-9_]', '_', file.stem)}_{digest}"
    mod = sys.modules.get(name)
    if mod is None:
        loader_spec = importlib.util.spec_from_file_location(name, file)
        if loader_spec is None or loader_spec.loader is None:
            raise StrategyError(f"strategy {spec!r}: cannot load {path} as Python")
        mod = importlib.util.module_from_spec(loader_spec)
        sys.modules[name] = mod  # dataclasses and pickling look their module up here
        try:
            loader_spec.loader.exec_module(mod)
        except Exception as e:
            del sys.modules[name]
            raise StrategyError(f"strategy {spec!r}: loading {path} failed: {type(e).__name__}: {e}") from None
    if not hasattr(mod, attr):
        raise StrategyError(f"strategy {spec!r}: {path} has no {attr}")
    return _check_class(getattr(mod, attr), spec)


_ENTRY_POINTS: dict[tuple[str, ...], dict[str, str]] = {}


def _entry_points() -> dict[str, str]:
    """name -> "module:Class" of the group, read once per import path: scanning every installed
    distribution's metadata costs milliseconds, and robots load their strategy at every episode."""
    key = tuple(sys.path)
    found = _ENTRY_POINTS.get(key)
    if found is None:
        found = {}
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            found.setdefault(ep.name, ep.value)  # the first distribution on the path wins, as importlib's
        _ENTRY_POINTS.clear()
        _ENTRY_POINTS[key] = found
    return found


def _entry_point(name: str) -> str | None:
    return _entry_points().get(name)


def entry_point_names() -> list[str]:
    """Names installed packages register under ``mazeswarm.strategies``."""
    return sorted(_entry_points())


def _builtin(sid: str, spec: str) -> type[Strategy]:
    module, attr = BUILTIN[sid].split(":")
    return _from_module(module, attr, spec)


def builtin_id(cls: type[Strategy]) -> str | None:
    """The built-in id of ``cls`` if it is a built-in strategy class itself (not a copy), else None.

    ``swarm.robot.strategies.dfs:DFS`` loads the very class ``dfs`` names, so it is the built-in ``dfs-v2``.
    """
    sid = getattr(cls, "id", None)
    if sid not in BUILTIN or sid in _REGISTERED:
        return None
    return sid if _builtin(sid, sid) is cls else None


def _plugin(cls: type[Strategy], spec: str) -> type[Strategy]:
    """A plug-in class, refused if it carries a built-in's id without being that built-in."""
    if cls.id in BUILTIN and builtin_id(cls) is None:
        raise StrategyError(f"strategy {spec!r} has the id {cls.id!r} of a built-in strategy but is another "
                            f"class; give it its own versioned id (results are named by it), or give "
                            f"{cls.id} to run the built-in")
    return cls


def load(spec: str) -> type[Strategy]:
    """The strategy class a spec names (see the module docstring for the forms and their precedence).

    Raises:
        StrategyError: Unknown name, unimportable module or file, not a proper Strategy subclass, or a
            plug-in that carries a built-in's id.
    """
    spec = str(spec).strip()
    if spec in _REGISTERED:
        return _REGISTERED[spec]
    sid = spec if spec in BUILTIN else aliases().get(spec)
    if sid in _REGISTERED:
        return _REGISTERED[sid]
    if sid in BUILTIN:
        shadowed = _entry_point(spec)
        if shadowed is not None:
            warnings.warn(f"strategy {spec!r} is the built-in {sid}; the entry point {spec!r} of "
                          f"{ENTRY_POINT_GROUP} ({shadowed}) is not used: give --strategy {shadowed} to run "
                          f"it", StrategyWarning, stacklevel=2)
        return _builtin(sid, spec)
    if ":" in spec:
        where, attr = spec.rsplit(":", 1)
        if not attr.isidentifier():
            raise StrategyError(f"strategy {spec!r}: {attr!r} is not a class name")
        if where.endswith(".py") or "/" in where or "\\" in where:
            return _plugin(_from_file(where, attr, spec), spec)
        return _plugin(_from_module(where, attr, spec), spec)
    target = _entry_point(spec)
    if target is not None:
        module, _, attr = target.partition(":")
        return _plugin(_from_module(module, attr, spec), spec)
    known = sorted({*aliases(), *entry_point_names()})
    raise StrategyError(f"unknown strategy {spec!r} (known: {', '.join(known)}; or give package.module:Class "
                        f"or path/to/file.py:Class)")


def resolve(spec: str) -> str:
    """The versioned id of the strategy a spec names.

    Raises:
        StrategyError: As :func:`load`.
    """
    return load(spec).id


def label(sid: str, params: dict[str, Any], defaults: dict[str, Any]) -> str:
    """A strategy's name in results: its id, plus the parameters that differ from their defaults, sorted.

    ``label("commrl-v1", {"share_q": False, ...}, {"share_q": True, ...}) == "commrl-v1[share_q=false]"``;
    with every parameter at its default the label is the bare id.
    """
    changed = {k: v for k, v in params.items() if k not in defaults or defaults[k] != v}
    if not changed:
        return sid
    return sid + "[" + ",".join(f"{k}={_text(v)}" for k, v in sorted(changed.items())) + "]"


def _text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def strategy_label(cls: type[Strategy], params: dict[str, Any]) -> str:
    """:func:`label` of a class with its checked parameters."""
    return label(cls.id, check_params(cls, params), check_params(cls, {}))


__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "StrategyError", "StrategyWarning", "aliases", "builtin_id",
           "entry_point_names", "label", "load", "names", "register", "resolve", "strategy_label"]
