"""Which team an episode of a sweep gets from ``--team FILE``: the file as it is, or its capabilities cycled.

A sweep reads its team file once (:meth:`TeamSource.read`) and gives every episode the team of one of two
rules, chosen by the sweep (``experiments.grids.CYCLED_TEAMS``):

* ``file`` (the loss, range and coverage sweeps): the file as it is, its starts included: exactly the run that
  ``python -m swarm.run --team FILE`` makes. The file must hold as many robots as every ``--robots`` value.
* ``cycle`` (the team-size sweep): a team of n robots from a file of m: robot i takes the capabilities of the
  file's robot ``i mod m`` (speed, sensing, depth, range; ``known`` as the file says) and its default start
  among n (``swarm.grid.start_cells``). A file's starts are for its own size, so the rule uses them at no
  size, and the sweep varies the size alone. The team's id is ``<stem>-cycled-<sha256[:12]>`` of its canonical
  JSON (``swarm.team.team_digest``): another size, or other capabilities, is another team.

Pure: reading the one file is the only I/O (``swarm.team.read_team_file``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from swarm.team import RobotSpec, Team, TeamError, read_team_file, team_digest, team_id

TEAM_RULES = ("file", "cycle")


def cycled_team(template: Team, n: int) -> Team:
    """A team of ``n`` robots from ``template``: robot i has the capabilities of template robot ``i mod m``,
    no start of its own (its default start among n) and ``known`` as the template."""
    m = len(template)
    return Team(tuple(RobotSpec(speed=r.speed, sensing=r.sensing, depth=r.depth, range_px=r.range_px)
                      for r in (template.robots[i % m] for i in range(n))), known=template.known)


@dataclass(frozen=True)
class TeamSource:
    """A sweep's team file, read once.

    Attributes:
        path: The file, absolute (episodes may run elsewhere: cluster workers get the team in the
            configuration, but ``config.json`` names the file).
        team: The team as the file gives it (starts not yet checked against a maze).
        file_id: The file's id, ``<stem>-<sha256[:12]>`` of its bytes (``swarm.team.team_id``).
        rule: ``file`` or ``cycle`` (the module docstring).
    """

    path: str
    team: Team
    file_id: str
    rule: str

    @classmethod
    def read(cls, path: str | Path, rule: str) -> TeamSource:
        """Read a team file.

        Raises:
            TeamError: Unreadable or not a team (one line naming the file and the key).
            ValueError: An unknown rule (a programming error, not bad input).
        """
        if rule not in TEAM_RULES:
            raise ValueError(f"team rule {rule!r} (expected one of {', '.join(TEAM_RULES)})")
        team, digest = read_team_file(path)
        absolute = str(Path(path).resolve())
        return cls(absolute, team, team_id(Path(path).stem, digest), rule)

    @property
    def name(self) -> str:
        """The name in a cycled team's id."""
        return f"{Path(self.path).stem}-cycled"

    def check_sizes(self, sizes: tuple[int, ...]) -> None:
        """Refuse team sizes the rule cannot make from this file (``file``: every size must be the file's).

        Raises:
            TeamError: One line saying which sizes and what to do instead.
        """
        m = len(self.team)
        other = [n for n in sizes if n != m]
        if self.rule == "file" and other:
            sizes_text = ",".join(map(str, sizes))
            raise TeamError(self.path, "robot", f"the file holds {m} robots but --robots is {sizes_text}: a "
                            f"team file is used as it is, at its own size (python -m experiments.team_sweep "
                            f"cycles a file's capabilities over team sizes)")

    def for_size(self, n: int) -> tuple[str | Team, str]:
        """What ``swarm.config.resolve_run`` gets for a team of ``n``: ``(team, team_name)``."""
        if self.rule == "file":
            return self.path, "team"
        return cycled_team(self.team, n), self.name

    def planned_id(self, n: int) -> str:
        """The ``team_id`` a run of ``n`` robots gets (what ``resolve_run`` computes, without a maze)."""
        if self.rule == "file":
            return self.file_id
        return team_id(self.name, team_digest(cycled_team(self.team, n)))


__all__ = ["TEAM_RULES", "TeamError", "TeamSource", "cycled_team"]
