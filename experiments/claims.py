"""The paper's claims as data (``claims.toml``), the metrics they name, and their evaluation on a table of
episodes: :func:`judge_all` (and :func:`judge`, one claim) gives what the report prints.

A claim is a verbatim quote, the sentence it comes from, the sweeps it applies to, the horizon it needs and
one or more *checks*. A check compares one metric between strategies (or against the paper's number) under a
condition. The decision rules (a check's outcome from its interval, Holm's correction across the checks of a
report, a claim's verdict from its checks) are experiments/verdicts.py; this module computes the numbers they
decide on and the text beside them. The claims file is read on first use (:func:`claims`), not at import.

A level ("covers 83%") is ``yes`` when its interval lies within the tolerance, ``no`` when the whole interval
is outside it. "Comparable" is ``yes`` when the interval of the difference, as a percentage of the two means'
average, lies within the tolerance (an equivalence test), ``no`` when it lies wholly outside. "The least
impact" and "at least as much" are non-inferiority checks: ``yes`` when the interval does not reach beyond the
margin on the wrong side (a tie counts), ``no`` when it lies wholly beyond it. "Within 400 iterations for all
mazes" needs every maze and seed.

Times to a coverage level are censored at the horizon: an episode that never reaches the level counts as
``max_ticks`` in the restricted mean time to the horizon (RMST, experiments/stats.py) and is counted beside
every number ("k never reached": censored).

Pairs: two strategies are compared on the episodes they share (the same maze, seed and level of the swept
parameter); the change between two levels (``rises``, ``falls``, ``least_impact``) pairs a strategy's episodes
at the two levels by maze and seed.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

from experiments.grids import PAPER_STRATEGIES
from experiments.stats import DEFAULT_METHOD, Estimate, Paired, estimate, paired, test_p
from experiments.verdicts import (  # noqa: F401 - re-exported: the report and the tests name them from here
    DIRECTION,
    DIRECTION_ONLY,
    HOLDS,
    INCONCLUSIVE,
    NA,
    NO,
    NOT,
    PARTLY,
    UNCLEAR,
    UNTESTABLE,
    VERDICTS,
    YES,
    combine,
    correct,
    equivalent,
    non_inferior,
)
from experiments.verdicts import direction as _direction
from experiments.verdicts import level as _level

CLAIMS_FILE = Path(__file__).with_name("claims.toml")
PAPER = ("dfs", "memory-greedy", "commrl")
TESTS = ("less", "more", "comparable", "level", "at_least", "rises", "falls", "least_impact", "within")
HORIZONS = ("any", "fixed")
RERUN_FIXED = "not testable with this table: rerun with --fixed-horizon"


# --------------------------------------------------------------------------------------------------- metrics

@dataclass(frozen=True)
class Metric:
    """A per-episode number. ``columns``: the table columns it needs (absent: not scored); ``curves``: it
    needs curves.parquet; ``better``: which way is good (the sign of a harm for ``least_impact``)."""

    label: str
    digits: int
    better: str  # "lower" | "higher"
    value: Callable[[dict], float | None]
    columns: tuple[str, ...] = ()
    curves: bool = False


def level_tick(r: dict, key: str) -> int | None:
    """A coverage level's tick, restricted to the horizon: ``max_ticks`` if never reached (censored there; the
    mean of these is the restricted mean time to the horizon, and the censored are counted beside it)."""
    return r[key] if r.get(key) is not None else r.get("max_ticks")


def _pct(key: str) -> Callable[[dict], float | None]:
    return lambda r: None if r.get(key) is None else 100.0 * r[key]


def _per_robot_tick(key: str) -> Callable[[dict], float | None]:
    def f(r: dict) -> float | None:
        if r.get(key) is None or not r.get("ticks") or not r.get("robots"):
            return None
        return r[key] / (r["ticks"] * r["robots"])
    return f


def _dropped_pct(r: dict) -> float | None:
    """(message, receiver) pairs lost to range or loss, as a percentage of all pairs."""
    if not r.get("msgs_sent"):
        return None
    return 100 * ((r.get("msgs_dropped_loss") or 0) + (r.get("msgs_dropped_range") or 0)) / r["msgs_sent"]


def _plain(key: str) -> Callable[[dict], float | None]:
    return lambda r: None if r.get(key) is None else float(r[key])


METRICS: dict[str, Metric] = {
    "t33": Metric("ticks to 33% (RMST)", 1, "lower", lambda r: level_tick(r, "ticks_to_33"), ("ticks_to_33",)),
    "t66": Metric("ticks to 66% (RMST)", 1, "lower", lambda r: level_tick(r, "ticks_to_66"), ("ticks_to_66",)),
    "t99": Metric("ticks to 99% (RMST)", 1, "lower", lambda r: level_tick(r, "ticks_to_99"), ("ticks_to_99",)),
    "t50_to_99": Metric("ticks from 50% to 99%", 1, "lower", _plain("t50_to_99"), curves=True),
    "coverage_at_10": Metric("coverage at tick 10 (%)", 1, "higher", _pct("coverage_at_10"), curves=True),
    "coverage_at_20": Metric("coverage at tick 20 (%)", 1, "higher", _pct("coverage_at_20"), curves=True),
    **{f"{m}_at_{c}": Metric(f"{m} at tick {c} (%)", 1, "higher" if m == "coverage" else "lower",
                             _pct(f"{m}_at_{c}"), (f"{m}_at_{c}",))
       for m in ("coverage", "overlap") for c in (100, 400)},
    "coverage": Metric("final coverage (%)", 1, "higher", _pct("coverage"), ("coverage",)),
    "overlap": Metric("final overlap (%)", 1, "lower", _pct("overlap"), ("overlap",)),
    "coverage_avg": Metric("coverage averaged over ticks (%)", 1, "higher", _pct("coverage_avg"),
                           ("coverage_avg",)),
    "overlap_avg": Metric("overlap averaged over ticks (%)", 1, "lower", _pct("overlap_avg"),
                          ("overlap_avg",)),
    "dropped_pct": Metric("messages dropped by range or loss (%)", 1, "lower", _dropped_pct,
                          ("msgs_sent", "msgs_dropped_loss", "msgs_dropped_range")),
    "bytes_per_robot_tick": Metric("bytes per robot per tick", 2, "lower", _per_robot_tick("bytes_tx"),
                                   ("bytes_tx",)),
    "msgs_per_robot_tick": Metric("messages per robot per tick", 3, "lower", _per_robot_tick("msgs_tx"),
                                  ("msgs_tx",)),
    "bytes_to_99": Metric("bytes to 99%", 0, "lower", _plain("bytes_to_99"), ("bytes_to_99",)),
    "msgs_to_99": Metric("messages to 99%", 1, "lower", _plain("msgs_to_99"), ("msgs_to_99",)),
}
# The second reading of "average coverage / overlap" (docs/experiments.md): averaged over ticks.
TIME_AVERAGED = {"coverage": "coverage_avg", "overlap": "overlap_avg"}


# ------------------------------------------------------------------------------------------------ the data

@dataclass(frozen=True)
class Check:
    """One comparison of a claim (the fields of claims.toml's ``check``)."""

    test: str
    metric: str
    a: tuple[str, ...]
    b: tuple[str, ...] = ()
    target: float | None = None
    tol_abs: float | None = None
    tol_rel: float | None = None
    margin: float = 0.0
    relative: bool = False
    at: str = "all"
    value: float | None = None

    @property
    def tol(self) -> float | None:
        if self.tol_abs is not None:
            return self.tol_abs
        if self.tol_rel is not None:
            return self.tol_rel * abs(self.target if self.target is not None else 1.0)
        return None

    def paper(self, unit: str = "") -> str:
        """The paper's number with its tolerance, e.g. ``paper: +100 +- 25``."""
        if self.target is None:
            return ""
        sign = "+" if self.test in ("more", "less", "rises", "falls") else ""
        tol = f" +- {self.tol:g}" if self.tol is not None else ""
        return f"paper: {sign}{self.target:g}{unit}{tol}"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (a ``[[claim]]`` of claims.toml)."""

    id: str
    sweeps: tuple[str, ...]
    section: str
    quote: str
    source: str
    checks: tuple[Check, ...]
    horizon: str = "any"
    readings: bool = False
    comm: bool = False
    note: str = ""
    show: tuple[str, ...] = ()


def _tuple(x) -> tuple:
    return tuple(x) if isinstance(x, list) else (x,)


def load_claims(path: Path = CLAIMS_FILE) -> tuple[Claim, ...]:
    """Read and check claims.toml; ValueError naming the claim for anything malformed."""
    data = tomllib.loads(Path(path).read_text())
    out, seen = [], set()
    for raw in data.get("claim", []):
        cid = raw.get("id", "?")
        try:
            checks = []
            for c in raw["check"]:
                unknown = set(c) - set(Check.__dataclass_fields__)
                if unknown:
                    raise ValueError(f"unknown check fields {sorted(unknown)}")
                c = dict(c) | {"a": _tuple(c["a"]), "b": _tuple(c.get("b", []))}
                chk = Check(**c)
                if chk.test not in TESTS:
                    raise ValueError(f"unknown test {chk.test!r}")
                if chk.metric not in METRICS:
                    raise ValueError(f"unknown metric {chk.metric!r}")
                if any(s not in PAPER for s in chk.a + chk.b):
                    raise ValueError(f"strategies must be among {PAPER}")
                if chk.at not in ("all", "weak", "strong"):
                    raise ValueError(f"at = {chk.at!r} (expected all, weak or strong)")
                if chk.test in ("less", "more", "comparable", "at_least", "least_impact") and not chk.b:
                    raise ValueError(f"test {chk.test} needs b")
                if chk.test in ("level", "within") and chk.target is None:
                    raise ValueError(f"test {chk.test} needs a target")
                checks.append(chk)
            unknown = set(raw) - set(Claim.__dataclass_fields__) - {"check", "sweeps"}
            if unknown:
                raise ValueError(f"unknown fields {sorted(unknown)}")
            claim = Claim(id=cid, sweeps=tuple(raw["sweeps"]), section=raw["section"], quote=raw["quote"],
                          source=raw["source"], checks=tuple(checks), horizon=raw.get("horizon", "any"),
                          readings=raw.get("readings", False), comm=raw.get("comm", False),
                          note=raw.get("note", ""), show=tuple(raw.get("show", ())))
            if claim.horizon not in HORIZONS:
                raise ValueError(f"horizon = {claim.horizon!r}")
            if any(m not in METRICS for m in claim.show):
                raise ValueError("unknown metric in show")
            if cid in seen:
                raise ValueError("duplicate id")
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path}: claim {cid}: {e}") from None
        seen.add(cid)
        out.append(claim)
    return tuple(out)


@functools.cache
def claims() -> tuple[Claim, ...]:
    """The claims of claims.toml, read and checked on first use."""
    return load_claims()


def __getattr__(name: str):
    # ``CLAIMS`` reads the file when first asked for, so importing this module does no I/O.
    if name == "CLAIMS":
        return claims()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def claims_for(sweep: str) -> list[Claim]:
    return [c for c in claims() if sweep in c.sweeps]


def normalise(text: str) -> str:
    """What the quote check compares: whitespace collapsed, LaTeX's ``\\%`` read as ``%``."""
    return " ".join(text.replace("\\%", "%").split())


# ----------------------------------------------------------------------------------------------- the table

def base(label: str) -> str:
    """``commrl`` of ``commrl-v1`` or ``commrl-v1[share_q=false]``."""
    sid = label.split("[", 1)[0]
    return sid.rsplit("-v", 1)[0] if "-v" in sid else sid


def pick(labels, name: str) -> str | None:
    """The strategy label the paper's ``name`` stands for: its paper-era id if present, else the latest
    version without non-default parameters (a variant such as ``commrl-v1[share_q=false]`` is not the
    paper's strategy)."""
    cands = sorted({s for s in labels if base(s) == name and "[" not in s})
    if not cands:
        return None
    for s in PAPER_STRATEGIES:
        if s in cands:
            return s
    return cands[-1]


def ordered(labels) -> list[str]:
    """The paper's strategies first (dfs, memory-greedy, commrl, then frontier), each base's labels sorted."""
    rank = {b: i for i, b in enumerate(("dfs", "memory-greedy", "commrl", "frontier"))}
    return sorted(set(labels), key=lambda s: (rank.get(base(s), 99), s))


def is_extra(label: str) -> bool:
    """Not one of the paper's strategies: an extra baseline (frontier) or a variant with parameters."""
    return base(label) not in PAPER or "[" in label


def horizon_of(r: dict) -> str:
    """An older table has no ``horizon`` column: its episodes stopped at 99% coverage."""
    return r.get("horizon") or "coverage"


def curve_metrics(curves: list[dict] | None, rows: list[dict]) -> dict[str, dict[str, float]]:
    """Per episode, the numbers only the per-tick curves give: coverage at ticks 10 and 20 (the last value
    at or before the tick) and the ticks from 50% to 99% coverage (99%: ``max_ticks`` if never)."""
    if not curves:
        return {}
    by_ep: dict[str, list[tuple[int, float]]] = {}
    for c in curves:
        by_ep.setdefault(c["episode"], []).append((c["tick"], c["coverage"]))
    out = {}
    for r in rows:
        pts = sorted(by_ep.get(r["episode"], []))
        if not pts:
            continue
        d: dict[str, float] = {}
        for t in (10, 20):
            before = [v for tick, v in pts if tick <= t]
            d[f"coverage_at_{t}"] = before[-1] if before else pts[0][1]
        t50 = next((tick for tick, v in pts if v >= 0.5), None)
        t99 = level_tick(r, "ticks_to_99")
        d["t50_to_99"] = (t99 - t50) if t50 is not None and t99 is not None else None
        out[r["episode"]] = d
    return out


class Frame:
    """The episodes of one sweep's table, ready for claims: rows with the curve metrics added, the labels of
    the paper's strategies, the swept parameter's levels, the interval method."""

    def __init__(self, rows: list[dict], curves: list[dict] | None = None, ci: str = DEFAULT_METHOD) -> None:
        derived = curve_metrics(curves, rows)
        self.rows = [r | derived.get(r["episode"], {}) for r in rows]
        self.has_curves = bool(derived)
        self.sweep = rows[0]["sweep"] if rows else None
        self.param = {"loss": "loss", "range": "range", "team": "robots"}.get(self.sweep)
        self.ids = {n: pick((r["strategy"] for r in rows), n) for n in PAPER}
        self.columns = self._scored(rows)
        self.ci = ci
        self.horizons = sorted({horizon_of(r) for r in rows})
        self._levels = sorted({r[self.param] for r in rows}) if self.param else []

    @staticmethod
    def _scored(rows: list[dict]) -> set[str]:
        """The columns the table really has. A reader may fill a column an older table lacks with nulls: a
        column null in every row counts as absent, except where null means something (``ticks_to_*``: never
        reached; ``*_to_99``: when no episode reached 99% either)."""
        if not rows:
            return set()
        reached = any(r.get("ticks_to_99") is not None for r in rows)
        out = set()
        for c in rows[0]:
            if c.startswith("ticks_to_") or any(r.get(c) is not None for r in rows):
                out.add(c)
            elif c.endswith("_to_99") and not reached:
                out.add(c)
        return out

    def primary_horizon(self) -> str:
        """Claims that need no fixed horizon use the episodes that stopped at 99% when the table has both."""
        return "coverage" if "coverage" in self.horizons else "fixed"

    def levels(self) -> list[float]:
        return list(self._levels)

    def end(self, which: str) -> float:
        """The weak end of the sweep (the highest loss, the shortest range) or the strong end."""
        lv = self.levels()
        weak_is_high = self.param == "loss"
        return (lv[-1] if weak_is_high else lv[0]) if which == "weak" else (lv[0] if weak_is_high else lv[-1])

    def level_text(self, v: float) -> str:
        if self.param == "robots":
            return f"robots {v:g}"
        return f"loss {100 * v:g}%" if self.param == "loss" else f"range {v:g} px"

    def missing(self, metric: str) -> str | None:
        m = METRICS[metric]
        if m.curves and not self.has_curves:
            return "needs curves.parquet"
        lack = [c for c in m.columns if c not in self.columns]
        if lack:
            return f"not scored: the table has no {', '.join(lack)} column (older sweep)"
        return None

    def values(self, rows: list[dict], name: str, metric: str) -> dict[tuple, float | None]:
        """(maze_id, seed, loss, range) -> the metric, for the paper strategy ``name`` among ``rows``."""
        sid, f = self.ids[name], METRICS[metric].value
        return {(r["maze_id"], r["seed"], r["loss"], r["range"]): f(r) for r in rows if r["strategy"] == sid}


# ---------------------------------------------------------------------------------------------- evaluation

@dataclass(frozen=True)
class Part:
    """One check's outcome on one pair of strategies (or one strategy), the p-value of the test behind a
    finding (nan: no test), after the correction its Holm-adjusted p, and the numbers as text."""

    outcome: str
    text: str
    p: float = float("nan")
    q: float = float("nan")


@dataclass
class Judgement:
    """What the report prints for one claim."""

    claim: Claim
    verdict: str
    text: str
    condition: str
    parts: list[Part] = field(default_factory=list)
    alt_verdict: str | None = None  # the time-averaged reading's, when it differs


def n_note(keys) -> str:
    """``n = 17 mazes x 10 seeds`` (pairs or episodes), with levels when more than one."""
    keys = list(keys)
    mazes, seeds, levels = {k[0] for k in keys}, {k[1] for k in keys}, {k[2:] for k in keys}
    full = len(mazes) * len(seeds) * len(levels)
    text = f"n = {len(keys)}" + ("" if full == len(keys) else " pairs") + f": {len(mazes)} maze" \
        + ("s" if len(mazes) != 1 else "") + f" x {len(seeds)} seed" + ("s" if len(seeds) != 1 else "")
    return text + (f" x {len(levels)} levels" if len(levels) > 1 else "")


def exact(e: Estimate, p: float) -> float:
    """The p of a finding; 0 when every pair has the same difference (a point interval from n >= 2 values:
    nothing varies, so the finding is exact rather than tested)."""
    return 0.0 if e.has_ci and e.n >= 2 and e.lo == e.hi else p


class _Eval:
    """The evaluation of the checks of one claim on one set of rows (one horizon, one reading)."""

    def __init__(self, frame: Frame, rows: list[dict], swap: dict[str, str]) -> None:
        self.f, self.rows, self.swap = frame, rows, swap

    def metric(self, chk: Check) -> str:
        return self.swap.get(chk.metric, chk.metric)

    def at(self, chk: Check) -> tuple[list[dict], str] | str:
        """The rows of the check's condition and its text, or the reason it cannot be met."""
        f = self.f
        if chk.value is not None:
            if not f.param:
                return f"names a {chk.value:g} level but the table is not a loss or range sweep"
            if not any(math.isclose(v, chk.value) for v in f.levels()):
                return f"the table has no {f.level_text(chk.value)}"
            rows = [r for r in self.rows if math.isclose(r[f.param], chk.value)]
            return rows, f"at {f.level_text(chk.value)}"
        if chk.at in ("weak", "strong") and f.param:
            v = f.end(chk.at)
            return [r for r in self.rows if r[f.param] == v], f"at {f.level_text(v)}"
        return self.rows, ""

    def at_level(self, v: float) -> list[dict]:
        return [r for r in self.rows if r[self.f.param] == v]

    def est(self, values, keys) -> Estimate:
        return estimate([values[k] for k in keys], [k[0] for k in keys], self.f.ci)

    def pair(self, a: dict, b: dict, keys) -> Paired:
        return paired([a[k] for k in keys], [b[k] for k in keys], [k[0] for k in keys], self.f.ci)

    def p(self, d: dict, keys, shift: float = 0.0, alternative: str = "two-sided") -> float:
        """Wilcoxon p (Pratt; over maze means with the cluster method) of ``d[k] - shift``."""
        return test_p([d[k] - shift for k in keys], [k[0] for k in keys], self.f.ci, alternative)

    def band_p(self, d: dict, keys, lo: float, hi: float, outcome: str, e: Estimate) -> float:
        """The p of a band finding: inside [lo, hi] (yes: the larger of the two one-sided tests, TOST), or
        wholly above / below it (no: the one-sided test against the bound it clears)."""
        if outcome == YES:
            return max(self.p(d, keys, lo, "greater"), self.p(d, keys, hi, "less"))
        if outcome == NO:
            return self.p(d, keys, hi, "greater") if e.lo > hi else self.p(d, keys, lo, "less")
        return float("nan")

    def run(self, chk: Check) -> list[Part]:
        metric = self.metric(chk)
        if (why := self.f.missing(metric)) is not None:
            return [Part(NA, f"{METRICS[metric].label}: {why}")]
        lack = [n for n in chk.a + chk.b if self.f.ids[n] is None]
        if lack:
            return [Part(NA, f"the table lacks {', '.join(lack)}")]
        if chk.test in ("rises", "falls", "least_impact"):
            return self.change(chk, metric)
        sel = self.at(chk)
        if isinstance(sel, str):
            return [Part(NA, sel)]
        rows, where = sel
        if chk.test == "within":
            return [self.within(chk, metric, n, rows) for n in chk.a]
        if chk.test == "level":
            return [self.level(chk, metric, n, rows, where) for n in chk.a]
        return [self.compare(chk, metric, chk.a[0], b, rows, where) for b in chk.b]

    # one part each ------------------------------------------------------------------------------------

    def compare(self, chk: Check, metric: str, a: str, b: str, rows: list[dict], where: str) -> Part:
        m = METRICS[metric]
        va, vb = self.f.values(rows, a, metric), self.f.values(rows, b, metric)
        common = set(va) & set(vb)
        keys = sorted(k for k in common if va[k] is not None and vb[k] is not None)
        if not keys:
            why = (f"no episodes of {a} and {b} on one maze and seed" if not common else
                   f"no pair of episodes where both {a} and {b} have a value (never reached 99%?)")
            return Part(NA, f"{m.label}{' ' + where if where else ''}: {why}")
        p = self.pair(va, vb, keys)
        d = p.diff
        diffs = {k: va[k] - vb[k] for k in keys}
        unit, scale = "", 1.0
        if chk.relative:  # the difference as a percentage of a's mean (the denominator taken as known)
            mean_a = self.est(va, keys).mean
            if not mean_a:
                return Part(NA, f"{m.label}: {a}'s mean is 0, no relative difference")
            scale = 100.0 / mean_a
            d = d.scaled(scale)
            unit = "%"
        if chk.test in ("less", "more"):
            sign = -1.0 if chk.test == "less" else 1.0
            e = d.scaled(sign)
            outcome = _direction(e, chk.margin, chk.target, chk.tol)
            if outcome == NO and e.hi > chk.margin:  # refuted by the paper's number, not by the sign
                band = chk.target - chk.tol if e.hi < chk.target - chk.tol else chk.target + chk.tol
                alt = "less" if e.hi < chk.target - chk.tol else "greater"
                pv = self.p({k: sign * v * scale for k, v in diffs.items()}, keys, band, alt)
            else:
                pv = exact(e, p.p)
        elif chk.test == "at_least":
            outcome = non_inferior(d, chk.margin)
            pv = exact(d, self.p(diffs, keys, -chk.margin / scale, "greater" if outcome == YES else "less"))
        else:  # comparable: the CI of the difference within +-tol of the two means' average
            avg = (self.est(va, keys).mean + self.est(vb, keys).mean) / 2
            d = d.scaled(100.0 / avg) if avg else d
            unit, tol = "% of their average", 100 * (chk.tol_rel or 0.0)
            outcome = equivalent(d, tol)
            band = tol * avg / 100.0 if avg else tol
            pv = exact(d, self.band_p(diffs, keys, -band, band, outcome, d.scaled(avg / 100.0) if avg else d))
        paper = chk.paper(unit if chk.relative else "")
        if chk.test == "comparable":
            paper = f"comparable: within +-{100 * (chk.tol_rel or 0):g}%"
        text = (f"{m.label}{' ' + where if where else ''}: {a} {self.est(va, keys).fmt(m.digits)}, "
                f"{b} {self.est(vb, keys).fmt(m.digits)}; {a} - {b} {d.fmt(m.digits, signed=True)}{unit}"
                + (f" ({paper})" if paper else "") + f", Wilcoxon {p.fmt_p()}; {n_note(keys)}"
                + self.dropped(rows, (a, b), metric) + self.censored(rows, (a, b), metric))
        return Part(outcome, text, pv)

    def level(self, chk: Check, metric: str, a: str, rows: list[dict], where: str) -> Part:
        m = METRICS[metric]
        va = {k: v for k, v in self.f.values(rows, a, metric).items() if v is not None}
        if not va:
            return Part(NA, f"{m.label}: no episodes of {a} {where}".strip())
        keys = sorted(va)
        e = self.est(va, keys)
        text = (f"{m.label} of {a}{' ' + where if where else ''}: {e.fmt(m.digits)} "
                f"(paper: {chk.target:g} +- {chk.tol:g}); {n_note(keys)}" + self.dropped(rows, (a,), metric)
                + self.censored(rows, (a,), metric))
        outcome = _level(e, chk.target, chk.tol)
        return Part(outcome, text, exact(e, self.band_p(va, keys, chk.target - chk.tol, chk.target + chk.tol,
                                                        outcome, e)))

    def within(self, chk: Check, metric: str, a: str, rows: list[dict]) -> Part:
        m = METRICS[metric]
        sid = self.f.ids[a]
        mine = [r for r in rows if r["strategy"] == sid]
        if not mine:
            return Part(NA, f"no episodes of {a}")
        raw = metric.replace("t", "ticks_to_", 1) if metric in ("t33", "t66", "t99") else None
        by_maze: dict[str, list[bool]] = {}
        for r in mine:
            v = r.get(raw) if raw else m.value(r)
            by_maze.setdefault(r["maze"], []).append(v is not None and v <= chk.target)
        good = sum(all(v) for v in by_maze.values())
        eps = sum(sum(v) for v in by_maze.values())
        worst = max(mine, key=lambda r: (m.value(r) or math.inf, r["maze"]))
        text = (f"{a}: {good} of {len(by_maze)} mazes (every seed; {eps} of {len(mine)} episodes) within "
                f"{chk.target:g}; worst {worst['maze']} seed {worst['seed']}: {m.value(worst):.0f}"
                + (" (never reached)" if raw and worst.get(raw) is None else ""))
        return Part(YES if good == len(by_maze) else NO, text)

    def change(self, chk: Check, metric: str) -> list[Part]:
        """rises / falls / least_impact: a strategy's episodes at the sweep's two ends, paired by maze and
        seed. ``rises``: weak - strong > margin; ``falls``: strong - weak > margin; ``least_impact``: the harm
        (the change in the metric's bad direction) of ``a`` is not above that of any ``b`` (a tie counts: the
        CI of harm(b) - harm(a) must not reach below -margin; it is ``no`` when it lies wholly below)."""
        f, m = self.f, METRICS[metric]
        if not f.param:
            return [Part(NA, "needs a loss or range sweep")]
        if len(f.levels()) < 2:
            return [Part(NA, f"the table has one {f.param} level only")]
        strong, weak = f.end("strong"), f.end("weak")

        def delta(n: str, sign: float) -> dict[tuple, float]:
            """(maze, seed) -> sign * (value at the weak end - value at the strong end)."""
            s, w = ({k[:2]: v for k, v in f.values(self.at_level(e), n, metric).items()}
                    for e in (strong, weak))
            return {k: sign * (w[k] - s[k]) for k in s if k in w and s[k] is not None and w[k] is not None}

        span = f"{f.level_text(strong)} -> {f.level_text(weak)}"
        parts = []
        if chk.test in ("rises", "falls"):
            word, sign = ("rise", 1.0) if chk.test == "rises" else ("drop", -1.0)
            for n in chk.a:
                d = delta(n, sign)
                if not d:
                    parts.append(Part(NA, f"{m.label} of {n}: no maze and seed at both ends"))
                    continue
                keys = sorted(d)
                e = self.est(d, keys)
                text = (f"{m.label} of {n}, {span}: {word} {e.fmt(m.digits, signed=True)}"
                        + (f" ({chk.paper()})" if chk.target is not None else
                           f" (must exceed {chk.margin:g})" if chk.margin else "")
                        + f", Wilcoxon {self.pair(d, dict.fromkeys(d, 0.0), keys).fmt_p()}; {n_note(keys)}")
                outcome = _direction(e, chk.margin, chk.target, chk.tol)
                pv = exact(e, self.p(d, keys))
                if outcome == NO and e.hi > chk.margin:
                    lo_band = e.hi < chk.target - chk.tol
                    pv = self.p(d, keys, chk.target - chk.tol if lo_band else chk.target + chk.tol,
                                "less" if lo_band else "greater")
                parts.append(Part(outcome, text, pv))
            return parts
        sign = 1.0 if m.better == "lower" else -1.0  # harm: ticks up, coverage down
        word = "rise" if sign > 0 else "drop"
        ha = delta(chk.a[0], sign)
        for b in chk.b:
            hb = delta(b, sign)
            keys = sorted(set(ha) & set(hb))
            if not keys:
                parts.append(Part(NA, f"{m.label}: no maze and seed with {chk.a[0]} and {b} at both ends"))
                continue
            p = self.pair(hb, ha, keys)
            d = p.diff
            outcome = non_inferior(d, chk.margin)
            dd = {k: hb[k] - ha[k] for k in keys}
            pv = exact(d, self.p(dd, keys, -chk.margin, "greater" if outcome == YES else "less"))
            text = (f"{word} in {m.label}, {span}: {chk.a[0]} {self.est(ha, keys).fmt(m.digits, True)}, "
                    f"{b} {self.est(hb, keys).fmt(m.digits, True)}; {b} - {chk.a[0]} "
                    f"{p.diff.fmt(m.digits, signed=True)}, Wilcoxon {p.fmt_p()}; {n_note(keys)}")
            parts.append(Part(outcome, text, pv))
        return parts

    def dropped(self, rows: list[dict], names, metric: str) -> str:
        """Episodes left out because the metric is null (e.g. bytes to 99% of an episode that never got
        there)."""
        counts = []
        for n in names:
            k = sum(v is None for v in self.f.values(rows, n, metric).values())
            if k:
                counts.append(f"{k} of {n}")
        return f" ({', '.join(counts)} left out: never reached 99%)" if counts else ""

    def censored(self, rows: list[dict], names, metric: str) -> str:
        """How many episodes of a time metric never reached the level (censored at the horizon)."""
        raw = {"t33": "ticks_to_33", "t66": "ticks_to_66", "t99": "ticks_to_99"}.get(metric)
        if raw is None:
            return ""
        counts = []
        for n in names:
            sid = self.f.ids[n]
            k = sum(r.get(raw) is None for r in rows if r["strategy"] == sid)
            if k:
                counts.append(f"{k} of {n}")
        return f" ({', '.join(counts)} never reached it: censored at max_ticks)" if counts else ""


def _shown(frame: Frame, claim: Claim, rows: list[dict]) -> str:
    """The extra numbers printed beside a claim (communication cost: messages as well as bytes)."""
    out = []
    for metric in claim.show:
        m = METRICS[metric]
        if (why := frame.missing(metric)) is not None:
            out.append(f"{m.label}: {why}")
            continue
        cells = []
        for n in PAPER:
            if frame.ids[n] is None:
                continue
            v = {k: x for k, x in frame.values(rows, n, metric).items() if x is not None}
            keys = sorted(v)
            e = estimate([v[k] for k in keys], [k[0] for k in keys], frame.ci)
            cells.append(f"{n} {e.fmt(m.digits)}")
        out.append(f"{m.label}: " + ", ".join(cells))
    return "; ".join(out)


def condition(claim: Claim, frame: Frame) -> str:
    """The claim's condition as the report prints it: horizon, and the levels its checks look at."""
    out = ["fixed horizon"] if claim.horizon == "fixed" else []
    if frame.param and frame.levels():
        for c in claim.checks:
            if c.value is not None:
                text = frame.level_text(c.value)
            elif c.test in ("rises", "falls", "least_impact"):
                text = f"{frame.level_text(frame.end('strong'))} vs {frame.level_text(frame.end('weak'))}"
            elif c.at != "all":
                text = frame.level_text(frame.end(c.at))
            else:
                text = f"every {frame.param} level"
            if text not in out:
                out.append(text)
    return "; ".join(out)


@dataclass(frozen=True)
class Evaluation:
    """The numbers of one claim before the correction: its parts per reading (``final``, and
    ``time-averaged`` for ``readings = true``), or the reason it cannot be evaluated."""

    claim: Claim
    condition: str
    readings: tuple[tuple[str, tuple[Part, ...]], ...] = ()
    reason: str | None = None
    shown: str = ""


def evaluate(claim: Claim, frame: Frame) -> Evaluation:
    """Compute every check of ``claim`` on ``frame`` (outcomes before the multiplicity correction)."""
    cond = condition(claim, frame)
    if claim.horizon == "fixed":
        rows = [r for r in frame.rows if horizon_of(r) == "fixed"]
        if not rows:
            return Evaluation(claim, cond, reason=RERUN_FIXED)
    else:
        rows = [r for r in frame.rows if horizon_of(r) == frame.primary_horizon()]
    readings = [("final", {})] + ([("time-averaged", TIME_AVERAGED)] if claim.readings else [])
    out = []
    for name, swap in readings:
        ev = _Eval(frame, rows, swap)
        out.append((name, tuple(p for chk in claim.checks for p in ev.run(chk))))
    return Evaluation(claim, cond, tuple(out), shown=_shown(frame, claim, rows) if claim.show else "")


def corrected(evaluations: list[Evaluation]) -> list[Evaluation]:
    """Holm's correction (experiments/verdicts.py) across every finding of every claim and reading."""
    flat = [p for e in evaluations for _, parts in e.readings for p in parts]
    outcomes, adjusted = correct([p.outcome for p in flat], [p.p for p in flat])
    fixed = iter([replace(p, outcome=o, q=q) for p, o, q in zip(flat, outcomes, adjusted)])
    return [replace(e, readings=tuple((name, tuple(next(fixed) for _ in parts)) for name, parts in e.readings))
            for e in evaluations]


def render_part(part: Part, before: str) -> str:
    """A part's text with its Holm-adjusted p and outcome (and the outcome the correction took back)."""
    holm = "" if math.isnan(part.q) else f", Holm p = {part.q:.2g}" if part.q >= 0.001 else ", Holm p < 0.001"
    was = f" after Holm; {before} before" if before != part.outcome else ""
    return f"{part.text}{holm} [{part.outcome}{was}]"


def judge_all(claims_: list[Claim], frame: Frame, raw: list[Evaluation] | None = None) -> list[Judgement]:
    """Evaluate ``claims_`` on ``frame`` as one family: Holm across all their findings, then each claim's
    verdict (experiments/verdicts.py) and the text the report prints. The time-averaged reading's verdict is
    reported beside the primary one when it differs."""
    raw = raw if raw is not None else [evaluate(c, frame) for c in claims_]
    out = []
    for before, ev in zip(raw, corrected(raw)):
        if ev.reason is not None:
            out.append(Judgement(ev.claim, UNTESTABLE, ev.reason, ev.condition))
            continue
        results = [(name, parts, combine([p.outcome for p in parts])) for name, parts in ev.readings]
        texts = []
        for (name, parts, _), (_, old) in zip(results, before.readings):
            body = "; ".join(render_part(p, o.outcome) for p, o in zip(parts, old))
            texts.append(body if len(results) == 1 else f"{name}: {body}")
        verdict, parts = results[0][2], list(results[0][1])
        alt = results[1][2] if len(results) > 1 and results[1][2] != verdict else None
        if ev.shown:
            texts.append(ev.shown)
        out.append(Judgement(ev.claim, verdict, "<br>".join(texts), ev.condition, parts, alt))
    return out


def judge(claim: Claim, frame: Frame) -> Judgement:
    """:func:`judge_all` of one claim (its checks are the family of the correction)."""
    return judge_all([claim], frame)[0]
