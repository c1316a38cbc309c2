"""Reading a radio configuration: shipped profiles, JSON/TOML files, CORE scenario XML, command-line flags.

One function, :func:`resolve_profile`, turns (a shipped profile, an optional file, explicit overrides) into the
:class:`netem.core.RadioProfile` of a run; netem, world (for config.json), the launcher's CLI and the simulator
all call it, so they can never disagree. Precedence, lowest to highest:

1. the shipped profile (``--profile``, default ``paper``);
2. the file (``--radio FILE``): every key it sets;
3. explicit flags (``--loss``, ``--range``, ``--loss-model``, ``--loss-range``, ``--loss-factor``,
   ``--burst-len``, ``--wall-loss``): a flag that was given wins over the file.

File formats (chosen by extension: ``.json``, ``.toml``, ``.xml``; otherwise by the first character):

* JSON or TOML: a flat table of :class:`RadioProfile` fields (``range_px``, ``loss``, ``delay_us``,
  ``bandwidth_bps``, ``jitter_us``, ``loss_model``, ``loss_range_px``, ``loss_factor``, ``burst_len``,
  ``wall_loss``, ``name``). An unknown key or a value of the wrong type is an error. ``tick_s`` is not a radio
  setting but the run's clock (``--tick-ms``), so a file may not set it: world, netem and the simulator must
  agree on it.
* CORE scenario XML, read as CORE reads it (``core/xml/corexml.py``; CORE 4.x's ``xmlparser1.py``): the first
  wireless network in document order, either

  - a WLAN with CORE's ``basic_range`` model: CORE 4.x's NMF-plan channel (``<channel><type domain="CORE">
    basic_range</type><parameter name="range">...``, as in the reference ``maze.xml``; a wireless channel with
    no CORE type is basic_range too), or CORE 5-9's ``<network type="WIRELESS_LAN">`` with its
    ``<mobility_configuration node="ID" model="basic_range">`` if there is one (CORE's writer leaves the block
    out when nothing differs from the defaults, and CORE then loads the defaults: ``Session.add_node`` gives
    every WLAN ``basic_range``). Its parameters ``range``, ``bandwidth``, ``jitter``, ``delay`` and ``error``
    (a percentage) map onto ``range_px``, ``bandwidth_bps`` (0 = unlimited), ``jitter_us``, ``delay_us`` and
    ``loss``; one the file leaves out takes CORE's default (``BasicRangeModel.options``: range 275, bandwidth
    54000000, jitter 0, delay 5000, error 0);
  - or CORE 9's wireless node, ``<network type="WIRELESS">`` with its ``<wireless><configuration name=...>``
    block: the ``wireless`` loss model, ``max-range``, ``bandwidth``, ``delay``, ``jitter``, ``loss-range``,
    ``loss-factor`` and ``loss`` (a percentage) onto ``range_px``, ``bandwidth_bps``, ``delay_us``,
    ``jitter_us``, ``loss_range_px``, ``loss_factor`` and ``loss``, CORE 9's defaults (``core/nodes/
    wireless.py``: 400, 54000000, 5000, 0, 300, 1.0, 0) for what it leaves out. ``movement`` must be 1:
    with 0, CORE links nothing by distance and leaves every link to its API, which a file cannot express.

Radio times are bounded where they are parsed (netem.core.RadioProfile): delay and jitter at most one day,
the tick between 0.1 ms and one hour, bandwidth at least 1 bit/s; so a packet's due tick always fits the
int64 tick counter. Files are read with swarm.paths.read_bounded (a regular file of at most 8 MiB).

Every error is a :class:`RadioConfigError` whose ``str`` is one line naming the file (and line and column where
the parser knows them), for the command line's exit-status-2 contract.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from netem.core import PROFILES, RadioProfile
from netem.models import LOSS_MODELS
from swarm.flag_types import input_file, non_negative, probability
from swarm.paths import MAX_RADIO_BYTES, PathError, read_bounded

# CORE's basic_range parameters and their defaults (core/location/mobility.py, BasicRangeModel.options).
CORE_BASIC_RANGE_DEFAULTS = {"range": 275.0, "bandwidth": 54_000_000.0, "jitter": 0.0, "delay": 5000.0,
                             "error": 0.0}
# CORE 9's wireless node options and their defaults (core/nodes/wireless.py, WirelessNode.options).
CORE_WIRELESS_DEFAULTS = {"max-range": 400.0, "bandwidth": 54_000_000.0, "delay": 5000.0, "jitter": 0.0,
                          "loss-range": 300.0, "loss-factor": 1.0, "loss": 0.0}
# Flag destination (argparse) -> RadioProfile field, for the flags that override a file.
FLAG_FIELDS = {"loss": "loss", "range": "range_px", "loss_model": "loss_model", "loss_range": "loss_range_px",
               "loss_factor": "loss_factor", "burst_len": "burst_len", "wall_loss": "wall_loss"}
_FIELD_TYPES = {f.name: f.type for f in fields(RadioProfile)}
# What a JSON/TOML file may set: everything but the tick length, which belongs to the run's clock.
FILE_KEYS = tuple(k for k in _FIELD_TYPES if k != "tick_s")
_TIME_FIELDS = ("delay_us", "jitter_us", "bandwidth_bps")


class RadioConfigError(ValueError):
    """A radio configuration that cannot be used; ``str(e)`` is one line naming the file."""


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _check_value(path: str, key: str, value: Any) -> Any:
    """A file's value for ``key``, type-checked against the RadioProfile field."""
    kind = _FIELD_TYPES[key]
    if kind == "str":
        if not isinstance(value, str):
            raise RadioConfigError(f"{path}: {key} must be a string, got {value!r}")
        return value
    optional = "None" in kind
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RadioConfigError(f"{path}: {key} must be a number, got {value!r}")
    return float(value)


def _from_table(path: str, table: dict) -> dict[str, Any]:
    if "tick_s" in table:
        raise RadioConfigError(f"{path}: tick_s is the run's clock (--tick-ms), not a radio setting")
    unknown = sorted(set(table) - set(FILE_KEYS))
    if unknown:
        raise RadioConfigError(f"{path}: unknown key{'s' if len(unknown) > 1 else ''} "
                               f"{', '.join(map(repr, unknown))} (allowed: {', '.join(FILE_KEYS)})")
    return {k: _check_value(path, k, v) for k, v in table.items()}


def _read_json(path: str, text: str) -> dict[str, Any]:
    try:
        table = json.loads(text)
    except json.JSONDecodeError as e:
        raise RadioConfigError(f"{path}:{e.lineno}:{e.colno}: malformed JSON: {e.msg}") from None
    if not isinstance(table, dict):
        raise RadioConfigError(f"{path}: expected a JSON object of radio settings, "
                               f"got {type(table).__name__}")
    return _from_table(path, table)


def _read_toml(path: str, text: str) -> dict[str, Any]:
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise RadioConfigError(f"{path}: malformed TOML: {_one_line(e)}") from None
    return _from_table(path, table)


def _local(tag: object) -> str:
    """An element's tag without its namespace: CORE 4.x files declare xmlns="nmfPlan", later ones none."""
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _configurations(el: ET.Element) -> dict[str, str]:
    """``<configuration name=... value=...>`` children of a CORE 5-9 element, as CORE reads them."""
    return {c.get("name", ""): c.get("value", "") for c in el if _local(c.tag) == "configuration"}


def _core_radios(root: ET.Element) -> list[tuple[str, str, dict[str, str]]]:
    """Every wireless network of a CORE scenario that CORE would give a radio, in document order, as
    (where, ``basic_range`` or ``wireless``, {parameter: text as written})."""
    parent = {child: el for el in root.iter() for child in el}
    mobility: dict[str, dict[str, str]] = {}
    for el in root.iter():
        if _local(el.tag) == "mobility_configuration" and el.get("model") == "basic_range":
            mobility.setdefault(el.get("node", "?"), _configurations(el))
    wlans = {el.get("id") for el in root.iter()
             if _local(el.tag) == "network" and el.get("type") == "WIRELESS_LAN"}
    found = []
    for el in root.iter():
        tag = _local(el.tag)
        if tag == "channel":  # CORE 4.x NMF plan
            core_types = [(c.text or "").strip() for c in el
                          if _local(c.tag) == "type" and c.get("domain") == "CORE"]
            net = parent.get(el)
            wireless = net is not None and any(
                _local(c.tag) == "type" and (c.text or "").strip() == "wireless" for c in net)
            # xmlparser1: a wireless channel's model is its CORE type, basic_range when it names none.
            if "basic_range" in core_types or (wireless and not core_types):
                params = {c.get("name", ""): (c.text or "").strip()
                          for c in el if _local(c.tag) == "parameter"}
                found.append((f"WLAN {el.get('id') or el.get('name') or 'channel'}", "basic_range", params))
        elif tag == "network" and el.get("type") == "WIRELESS_LAN":  # CORE 5-9: defaults if no block
            node = el.get("id", "?")
            found.append((f"WLAN node {node}", "basic_range", mobility.get(node, {})))
        elif tag == "network" and el.get("type") == "WIRELESS":  # CORE 9's wireless node
            block = next((c for c in el if _local(c.tag) == "wireless"), None)
            found.append((f"wireless node {el.get('id', '?')}", "wireless",
                          _configurations(block) if block is not None else {}))
        elif (tag == "mobility_configuration" and el.get("model") == "basic_range"
              and el.get("node") not in wlans):
            # A basic_range block whose WLAN the file does not declare (a fragment): read it as that WLAN's.
            found.append((f"WLAN node {el.get('node', '?')}", "basic_range", _configurations(el)))
    return found


def _numbers(path: str, where: str, given: dict[str, str], defaults: dict[str, float]) -> dict[str, float]:
    """The parameters of ``defaults`` as numbers: the file's where it gives one, else CORE's default."""
    values = {}
    for name, default in defaults.items():
        raw = given.get(name)
        try:
            values[name] = default if raw is None or raw.strip() == "" else float(raw)
        except ValueError:
            raise RadioConfigError(f"{path}: {where}: parameter {name} is not a number: {raw!r}") from None
        if not 0 <= values[name] < math.inf:
            raise RadioConfigError(f"{path}: {where}: parameter {name} must be a finite number >= 0, "
                                   f"got {raw!r}")
    return values


def _read_core_xml(path: str, text: str) -> dict[str, Any]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        line, col = e.position
        # The position leads our message; ElementTree's own copy at its end would repeat it.
        reason = re.sub(r":? line \d+, column \d+$", "", _one_line(e))
        raise RadioConfigError(f"{path}:{line}:{col + 1}: malformed XML: {reason}") from None
    radios = _core_radios(root)
    if not radios:
        raise RadioConfigError(f"{path}: no WLAN with a basic_range model and no CORE 9 wireless node in "
                               f"this CORE scenario")
    where, kind, given = radios[0]
    name = f"core:{Path(path).name}"
    if kind == "wireless":
        movement = (given.get("movement") or "1").strip()
        if movement != "1":
            raise RadioConfigError(f"{path}: {where}: movement {movement!r}: with movement off CORE links "
                                   f"nodes only through its API, which mazeswarm does not model "
                                   f"(use movement 1)")
        v = _numbers(path, where, given, CORE_WIRELESS_DEFAULTS)
        if v["loss"] > 100:
            raise RadioConfigError(f"{path}: {where}: loss is a percentage in [0, 100], got {v['loss']:g}")
        return {"name": name, "loss_model": "wireless", "range_px": v["max-range"],
                "bandwidth_bps": v["bandwidth"] or math.inf, "delay_us": v["delay"], "jitter_us": v["jitter"],
                "loss_range_px": v["loss-range"], "loss_factor": v["loss-factor"], "loss": v["loss"] / 100.0}
    v = _numbers(path, where, given, CORE_BASIC_RANGE_DEFAULTS)
    if v["error"] > 100:
        raise RadioConfigError(f"{path}: {where}: error is a percentage in [0, 100], got {v['error']:g}")
    return {"name": name, "range_px": v["range"],
            # CORE treats bandwidth 0 as "no rate limit" (BasicRangeModel.values_from_config).
            "bandwidth_bps": v["bandwidth"] or math.inf, "jitter_us": v["jitter"],
            "delay_us": v["delay"], "loss": v["error"] / 100.0}


def read_radio_file(path: str | Path) -> dict[str, Any]:
    """The RadioProfile fields a radio file sets.

    Args:
        path: A JSON, TOML or CORE scenario XML file.

    Returns:
        Field name -> value, only the fields the file sets (for XML, all of the model's CORE parameters, and
        ``loss_model`` ``wireless`` for a CORE 9 wireless node).

    Raises:
        RadioConfigError: The file cannot be read (missing, not a regular file, larger than 8 MiB), is
            malformed, has unknown keys or wrong types, or (XML) has no basic_range WLAN or wireless node.
    """
    path = str(path)
    try:
        text = read_bounded(path, MAX_RADIO_BYTES).decode("utf-8")
    except PathError as e:
        raise RadioConfigError(f"{path}: cannot read radio file: {e.reason}") from None
    except UnicodeDecodeError as e:
        raise RadioConfigError(f"{path}: not UTF-8 text (byte {e.start})") from None
    suffix = Path(path).suffix.lower()
    head = text.lstrip()[:1]
    if suffix == ".xml" or (suffix not in (".json", ".toml") and head == "<"):
        table = _read_core_xml(path, text)
    elif suffix == ".json" or (suffix != ".toml" and head in ("{", "[")):
        table = _read_json(path, text)
    else:
        table = _read_toml(path, text)
    # The times are bounded whatever the other settings: say so here, naming the file (the whole profile is
    # checked again once flags and profile are merged in).
    try:
        RadioProfile(**{k: table[k] for k in _TIME_FIELDS if table.get(k) is not None})
    except ValueError as e:
        raise RadioConfigError(f"{path}: {_one_line(e)}") from None
    return table if "name" in table else {"name": Path(path).stem, **table}


def resolve_profile(profile: str | RadioProfile = "paper", radio: str | Path | None = None,
                    **overrides: Any) -> RadioProfile:
    """The radio of a run: a shipped profile, then a file's settings, then explicit overrides.

    Args:
        profile: A shipped profile name (netem.core.PROFILES) or a RadioProfile to start from.
        radio: Optional JSON/TOML/CORE XML file (see the module docstring).
        **overrides: RadioProfile fields that win over the file; a None value means "not given" and is
            skipped (so argparse defaults of None pass straight through).

    Returns:
        The validated profile.

    Raises:
        RadioConfigError: A bad file, an unknown profile or field, or settings RadioProfile rejects (the
            message names the file when there is one).
    """
    if isinstance(profile, RadioProfile):
        base = profile
    elif profile in PROFILES:
        base = PROFILES[profile]
    else:
        raise RadioConfigError(f"unknown radio profile {profile!r} "
                               f"(choose from {', '.join(sorted(PROFILES))})")
    settings = dict(read_radio_file(radio)) if radio is not None else {}
    unknown = sorted(set(overrides) - set(_FIELD_TYPES))
    if unknown:
        raise RadioConfigError(f"unknown radio setting(s) {', '.join(unknown)}")
    settings.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return replace(base, **settings)
    except ValueError as e:
        where = f"{radio}: " if radio is not None else ""
        raise RadioConfigError(f"{where}{_one_line(e)}") from None


# -- command line ------------------------------------------------------------------------------------------

def _burst(text: str) -> float:
    v = non_negative(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text} must be >= 1 (packets)")
    return v


def add_radio_flags(p: argparse.ArgumentParser) -> None:
    """The radio-file and loss-model flags shared by ``python -m netem``, ``python -m world`` and
    ``python -m swarm.run``. Their defaults are None ("not given"), so a file's value stands unless a flag is
    given (:func:`resolve_profile`)."""
    p.add_argument("--radio", default=None, metavar="FILE", type=input_file(MAX_RADIO_BYTES),
                   help="radio settings: JSON/TOML of RadioProfile fields or a CORE scenario XML (its "
                        "basic_range WLAN or CORE 9 wireless node; a regular file of at most 8 MiB); "
                        "explicit flags override it (docs/radio.md)")
    p.add_argument("--loss-model", choices=LOSS_MODELS, default=None,
                   help="range (CORE basic range, the default), wireless (CORE 9 distance ramp), gilbert "
                        "(bursty), walls (maze walls attenuate)")
    p.add_argument("--loss-range", type=non_negative, default=None,
                   help="wireless: px where the loss ramp starts (default 0.75 x range)")
    p.add_argument("--loss-factor", type=non_negative, default=None,
                   help="wireless: loss at max-range as a multiple of 100%% (default 1)")
    p.add_argument("--burst-len", type=_burst, default=None,
                   help="gilbert: mean burst length, packets (default 4)")
    p.add_argument("--wall-loss", type=probability, default=None,
                   help="walls: per-wall loss q, P(deliver) = (1 - loss)(1 - q)^walls (default 0.1)")


def profile_from_args(args: argparse.Namespace) -> RadioProfile:
    """:func:`resolve_profile` from parsed flags (``profile``, ``radio`` and the overriding flags; missing
    attributes count as not given, so a parser without some of the flags works too). A ``tick_ms`` flag sets
    the profile's tick length, so that world's record and netem's radio agree with the run's clock.

    Raises:
        RadioConfigError: As :func:`resolve_profile`.
    """
    overrides = {field: getattr(args, dest, None) for dest, field in FLAG_FIELDS.items()}
    tick_ms = getattr(args, "tick_ms", None)
    overrides["tick_s"] = None if tick_ms is None else tick_ms / 1000.0
    return resolve_profile(getattr(args, "profile", "paper"), getattr(args, "radio", None), **overrides)


def radio_flag_args(radio: str | None = None, **settings: Any) -> list[str]:
    """The command-line flags that pass a radio file and loss-model settings on to a child process.

    Args:
        radio: The file, or None.
        **settings: Flag destinations of :data:`FLAG_FIELDS` other than loss and range (which the launcher
            always passes); None values are left out.

    Returns:
        e.g. ``["--radio", "maze.xml", "--loss-model", "walls", "--wall-loss", "0.3"]``.
    """
    out = ["--radio", str(radio)] if radio is not None else []
    for dest, value in settings.items():
        if dest not in FLAG_FIELDS:
            raise KeyError(f"not a radio flag: {dest}")
        if value is not None:
            out += [f"--{dest.replace('_', '-')}", value if isinstance(value, str) else repr(float(value))]
    return out
