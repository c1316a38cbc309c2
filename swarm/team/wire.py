"""A robot's capabilities as the robots' setup message carries them (swarm.protocol). Pure."""

from __future__ import annotations

from typing import Any

from swarm.team.model import RobotSpec, TeamError, _is_int, _show


def spec_to_wire(spec: RobotSpec) -> list[Any]:
    """A spec's capabilities as the robots' setup carries them (swarm.protocol): ``[speed, depth, range]``,
    depth 0 for ``cell`` sensing, range None for "the run's range". The start travels apart (every robot's,
    :class:`TeamView`), so the list is 3 small values whatever the maze."""
    return [spec.speed, spec.depth if spec.sensing == "corridor" else 0, spec.range_px]


def spec_from_wire(item: Any, source: str = "setup") -> RobotSpec:
    """The inverse of :func:`spec_to_wire` (start None).

    Raises:
        TeamError: Not ``[speed, depth, range]`` or a bad value.
    """
    if not isinstance(item, list | tuple) or len(item) != 3 or not _is_int(item[1]):
        raise TeamError(source, "robot", f"not [speed, depth, range]: {_show(item)}")
    speed, depth, range_px = item
    if depth:
        return RobotSpec(speed=speed, sensing="corridor", depth=depth, range_px=range_px)
    return RobotSpec(speed=speed, range_px=range_px)
