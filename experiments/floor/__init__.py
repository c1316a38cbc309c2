"""The lockstep floor: what a tick costs when the processes do nothing but pass the runtime's messages.

Two floors, each one OS process per role (experiments.floor.roles), started and measured by
experiments.floor.driver; ``python -m experiments.bench_floor`` prints both, ``python -m
experiments.bench_tick`` prints them beside the runtime.

* **same topology** (``direct``): the runtime's own processes, links and messages with no work. world, netem
  and N robots are Zenoh peers with the runtime's config (swarm.transport.flags.zenoh_config: authentication,
  access control, netem's two sessions, link lease, thread settings); robots connect to world and to netem,
  netem to world. Per tick world publishes ``pos`` to netem and ``obs/K`` to each robot, each robot publishes
  ``out/K`` to netem, netem publishes one ``flush`` to world: 2N + 2 messages, encoded and decoded with
  swarm.protocol (a robot's observation as the runtime's robot decodes it, swarm.robot.wire), of the runtime's
  sizes (each robot broadcasts its cell as dfs does; each observation carries
  the deliveries of (1 - loss) (N - 1) teammates, as a run at the default range does). No strategy, no radio
  decisions, no arbitration, no files, no recording.
* **relay** (the floor of earlier versions): world hosts a Zenoh router; the N robots and a relay (standing in
  for netem) are its clients, without authentication. world publishes one tick message that every robot
  subscribes to, each robot replies with a small intent, the relay publishes ``flush`` once it holds all N.
  N + 2 messages a tick, every one through the router: another topology, kept for comparison.
"""
