"""In-process lockstep simulator: the same pure cores as the distributed runtime, no Zenoh.

It performs the steps of DESIGN section 3 in exactly the order the processes do, feeding the agents the same
msgpack bytes, so its metrics equal a real multi-process run's bit for bit (a test checks this). Use it to
develop strategies and for the strategy conformance check; experiments run the real runtime.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from netem.config import resolve_profile
from netem.core import PROFILES, Radio, RadioProfile
from swarm import seeding
from swarm.protocol import Observation
from swarm.robot.agent import Agent
from world.core import World
from world.maze import Maze, start_cells
from world.metrics import metrics_row


@dataclass
class SimResult:
    summary: dict
    rows: list[dict]
    trajectories: list[tuple[int, int, int, int]]
    radio: Radio = field(repr=False)
    agents: list[Agent] = field(repr=False)


def simulate(maze: Maze, strategy: str, robots: int = 4, loss: float | None = 0.0,
             range_px: float | None = 1500.0, seed: int = 1, max_ticks: int = 1000,
             profile: RadioProfile | str | None = None, starts: list[tuple[int, int]] | None = None, *,
             radio: str | None = None, loss_model: str | None = None, loss_range: float | None = None,
             loss_factor: float | None = None, burst_len: float | None = None,
             wall_loss: float | None = None, stop_on_coverage: bool = True) -> SimResult:
    """Run one episode in this process and return its summary, metrics rows and trajectories.

    The radio is resolved as netem resolves it (netem.config.resolve_profile): ``profile`` (default
    ``paper``), then the ``radio`` file, then the explicit settings; a None setting is "not given". As in
    ``swarm.launch.RunSpec``, ``loss`` and ``range_px`` are explicit by default (0.0 and 1500 px): pass None to
    take them from the file or profile. The ``walls`` loss model reads the walls of ``maze``.
    ``stop_on_coverage=False`` runs all ``max_ticks`` (world's ``--no-stop-on-coverage``).
    """
    prof = resolve_profile(profile or PROFILES["paper"], radio, loss=loss, range_px=range_px,
                           loss_model=loss_model, loss_range_px=loss_range, loss_factor=loss_factor,
                           burst_len=burst_len, wall_loss=wall_loss)
    starts = starts or start_cells(maze, robots)
    world = World(maze, starts)
    net = Radio(robots, prof, seeding.stream(seed, seeding.NETEM), maze.walls if prof.loss_model == "walls" else None)
    H, W = maze.walls.shape
    agents = [Agent(k, robots, W, H, strategy, seed) for k in range(robots)]
    rows = [metrics_row(world, None, {})]
    traj = [(0, k, x, y) for k, (x, y) in world.live_cells().items()]
    inbox: dict[int, list[tuple[int, bytes]]] = {}
    while not (world.complete and stop_on_coverage) and world.t < max_ticks:
        t = world.t
        cells = world.live_cells()
        intents, batches = {}, {}
        for k in cells:
            x, y, w = world.observation(k)
            obs = Observation(t=t, robot=k, x=x, y=y, walls=w, width=W, height=H, n_robots=robots)
            intents[k], batches[k] = agents[k].step(obs, inbox.get(k, []))
        comm = net.submit(t, cells, batches)
        inbox = net.deliveries(t + 1, set(cells))
        res = world.step(intents)
        rows.append(metrics_row(world, res, comm))
        traj.extend((world.t, k, x, y) for k, (x, y) in world.live_cells().items())
    summary = world.summary() | {"comm": dict(net.totals)}
    return SimResult(summary=summary, rows=rows, trajectories=traj, radio=net, agents=agents)
