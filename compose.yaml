# A live swarm: world (with a live Rerun web viewer), netem and ROBOTS robots, each in its own container,
# on the real-time clock. Settings come from the environment (or a .env file), with defaults:
#   MAZE=2012japan-ef STRATEGY=dfs LOSS=0.05 RANGE=1500 TICK_MS=500 ROBOTS=4 MAX_TICKS=1000 RUN_ID=live
#   RUNS_DIR=./runs VIEWER_PORT=9090 GRPC_PORT=9876 PUBLISH_IP=0.0.0.0 (host folder for the runs; host ports
#   of the live viewer and the host address they are published on: PUBLISH_IP=127.0.0.1 keeps them local)
#   docker compose up --build                  # then open the printed viewer URL
#   ROBOTS=8 docker compose up --build         # more robots: ids are handed out by world (--id auto)
#   TEAM=/teams/mixed.toml docker compose up --build   # a heterogeneous team (docs/teams.md): TEAM names a file
#       in TEAM_DIR (default ./examples/teams), mounted read-only on /teams in world; it needs ROBOTS robots
# Recordings and summaries land in $RUNS_DIR/$RUN_ID/ (./runs/live/ by default).
# The run's configuration (maze, strategy, radio, seed, clock) is world's alone: world writes it to config.json
# and hands netem and the robots their parts with tick 0 (swarm/config.py), so nothing else takes those flags.
# The run stops by itself at 99% coverage or MAX_TICKS.
# Zenoh authentication, access control and mutual TLS are on (swarm/transport/access.py): the one-shot `keys` service
# writes fresh credentials and certificates on every `up` into two volumes, all of them for world and netem,
# only the claimant's for the robots (each robot gets its own password, key and certificate from world with its
# id, over TLS). `docker compose down -v` deletes them.
x-common: &common
  image: mazeswarm:latest  # built once, by world's `build:`; netem and the robots run the same image
  restart: "no"
  environment: &env
    ZENOH_RUNTIME: "(app: (worker_threads: 1), acc: (worker_threads: 1), tx: (worker_threads: 1), rx: (worker_threads: 1), net: (worker_threads: 1))"

services:
  keys:
    <<: *common
    command: >
      python -m swarm.transport.access /keys/infra --robots ${ROBOTS:-4} --claimant-dir /keys/robots --tls
    volumes:
      - infra-keys:/keys/infra
      - robot-keys:/keys/robots

  world:
    <<: *common
    build: .
    command: >
      python -m world --run-id ${RUN_ID:-live} --listen tls/0.0.0.0:7447 --auth /keys
      --maze ${MAZE:-2012japan-ef} --robots ${ROBOTS:-4} --strategy ${STRATEGY:-dfs}
      --loss ${LOSS:-0.05} --range ${RANGE:-1500} --seed ${SEED:-1} --max-ticks ${MAX_TICKS:-1000}
      --team=${TEAM:-}
      --clock realtime --tick-ms ${TICK_MS:-500} --out /runs/${RUN_ID:-live}
      --grpc-port ${GRPC_PORT:-9876} --web-port ${VIEWER_PORT:-9090} --viewer-bind 0.0.0.0
      --viewer-host ${VIEWER_HOST:-localhost}
      --join-timeout 300 --linger ${LINGER_S:-5}
    ports:  # same number inside and out: the printed URL names the gRPC port the browser must reach
      - "${PUBLISH_IP:-0.0.0.0}:${VIEWER_PORT:-9090}:${VIEWER_PORT:-9090}"   # the web viewer
      - "${PUBLISH_IP:-0.0.0.0}:${GRPC_PORT:-9876}:${GRPC_PORT:-9876}"       # its gRPC data stream (the browser connects here too)
    volumes:
      - ${RUNS_DIR:-./runs}:/runs
      - infra-keys:/keys:ro
      - ${TEAM_DIR:-./examples/teams}:/teams:ro  # team files for TEAM (world alone reads the team)
    depends_on:
      keys: {condition: service_completed_successfully}

  netem:
    <<: *common
    command: >
      python -m netem --run-id ${RUN_ID:-live} --listen tls/0.0.0.0:7448 --connect tls/world:7447 --auth /keys
      --robots ${ROBOTS:-4} --join-timeout 300
    volumes:
      - infra-keys:/keys:ro
    depends_on: [world]

  robot:
    <<: *common
    command: >
      python -m swarm.robot --run-id ${RUN_ID:-live} --id auto --auth /keys
      --connect tls/world:7447 --connect tls/netem:7448
      --join-timeout 300 --idle-timeout 120
    volumes:
      - robot-keys:/keys:ro
    depends_on: [world, netem]
    deploy:
      replicas: ${ROBOTS:-4}

volumes:
  infra-keys:
  robot-keys:
