"""The reference optimum: lower bounds on a team's ticks to 99% coverage and offline plans that know the maze.

Pure code (no files, no processes): :mod:`.graph` (the cell graph of a maze), :mod:`.bounds` (the lower
bounds, each proven in its docstring), :mod:`.planner` (the min-max offline plan and its replay through the
world's rules) and :mod:`.gap` (strategies' ticks divided by the plan's and the bound's). The command line is
``python -m experiments.reference`` (plans) and ``python -m experiments.gap`` (the table); docs/optimum.md.
"""
