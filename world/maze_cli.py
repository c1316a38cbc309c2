"""``python -m world.maze_cli``: describe maze files, or list the shipped mazes (the maze core, world.maze, has
no command line of its own: it stays pure)."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from swarm.flag_types import Parser
from world.maze import MazeError, load_maze, reachable, shipped_mazes, start_cells


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: describe maze files, or list the shipped mazes.

    ``python -m world.maze_cli FILE_OR_NAME...`` prints, per maze, its name, size, sha256[:12] and the
    number of cells reachable from the first four start cells; ``--list`` prints the shipped names.

    Returns:
        0 on success, 2 on a bad maze or flag (one line ``python -m world.maze_cli: error: ...`` on stderr).
    """
    parser = Parser(prog="python -m world.maze_cli", description="Describe maze files, or list the shipped mazes.")
    parser.add_argument("mazes", nargs="*", metavar="FILE", help="maze file path or shipped maze name")
    parser.add_argument("--list", action="store_true", help="print the names of the shipped mazes")
    args = parser.parse_args(argv)
    if not args.mazes and not args.list:
        parser.error("give at least one FILE, or --list")
    if args.list:
        for name in shipped_mazes():
            print(name)
    for arg in args.mazes:
        try:
            maze = load_maze(arg)
        except MazeError as exc:
            print(f"{parser.prog}: error: {exc}", file=sys.stderr)
            return 2
        starts = start_cells(maze, min(4, maze.width * maze.height))
        count = int(reachable(maze, starts).sum())
        print(
            f"{maze.name}\t{maze.width}x{maze.height}\t{maze.sha256[:12]}\t"
            f"reachable {count}/{maze.width * maze.height}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
