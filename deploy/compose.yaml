# The chase as containers: a router, two compute nodes, the robot ugv0 and the world, each a
# zenoh client of the router (docs/deploy.md). Compose Specification (no `version:`): works
# with docker-compose 1.29 and `docker compose` v2. From a clone:
#
#   deploy/build-images.sh                                           # the image atoc:local
#   docker-compose -f deploy/compose.yaml up --exit-code-from world-sim
#
# world-sim logs the chase's progress and prints its report (JSON) on stdout at the end;
# `--exit-code-from world-sim` then stops every container and exits with world-sim's status.
# `--profile fleet` adds the robots ugv1…ugv9 on the same two nodes.
#
# Settings (environment of the `docker-compose` command):
#   ATOC_IMAGE       image (default atoc:local, what deploy/build-images.sh tags)
#   ATOC_DURATION_S  simulated seconds of the chase (default 60; realtime, so as many wall s)
#   ATOC_CLOCK       realtime (default) | lockstep: world-sim's and the agents' clock
#   ATOC_HORIZON     the agents' fixed horizon N (default 30)
#   ATOC_WORLD       world id (default `default`)
#   ATOC_FORMAT      payload format postcard | json (default postcard)
#   ATOC_REST_PORT   host port of the router's REST API (default 8000, on ATOC_REST_HOST,
#                    default 127.0.0.1): `curl 'http://127.0.0.1:8000/@/*/router'`
#   ATOC_WORLD_SIM_LOG  world-sim's log filter (default info,zenoh=error)
#   ATOC_LOG_FORMAT  text (default) | json: one JSON object per log line, for log collectors
#   RUST_LOG         every other service's log filter (default warn,zenoh=error: zenoh warns on
#                    every reply past its deadline, and under load that logging costs the CPU
#                    the chase needs: a fleet run missed 628 periods with it, 202 without)
#
# The images have no shell: every command and healthcheck is exec form.

# What every service shares. `./config` (deploy/config) is read-only at /etc/atoc.
x-common: &common
  image: ${ATOC_IMAGE:-atoc:local}
  restart: "no"
  volumes:
    - ./config:/etc/atoc:ro

# The shared settings, through the services' environment variables (atoc_bus::ServiceArgs).
x-env: &env
  ATOC_MODE: client
  ATOC_CONNECT: tcp/router:7447
  ATOC_WORLD: ${ATOC_WORLD:-default}
  ATOC_FORMAT: ${ATOC_FORMAT:-postcard}
  # world-sim's clock and the agents' (the compute nodes ignore it).
  ATOC_CLOCK: ${ATOC_CLOCK:-realtime}
  RUST_LOG: ${RUST_LOG:-warn,zenoh=error}
  ATOC_LOG_FORMAT: ${ATOC_LOG_FORMAT:-text}
  # The system's one configuration (deploy/config/system.toml, mounted): edit it and `up`
  # again, no rebuild. The images hold the same file built in.
  ATOC_CONFIG: ${ATOC_CONFIG:-/etc/atoc/system.toml}

# `atoc health` (exit 0 when the service's liveliness token is live, within 2 s) every 2 s.
x-health: &health
  interval: 2s
  timeout: 5s
  retries: 30
  start_period: 60s

# A client of the router. It may start before the router listens (its session retries the
# connection), so only world-sim waits for the others to be healthy. The dependency on the
# router's start orders the stop: compose stops dependents first, and the router last (a
# compute node whose router is gone first took the 10 s zenoh lease to stop).
x-client: &client
  <<: *common
  environment: *env
  depends_on: [router]

# A robot, created after the compute nodes (it finds them through their liveliness tokens,
# refreshed every second) and stopped before them.
x-agent: &agent
  <<: *client
  depends_on: [router, node0, node1]

# A robot of the fleet profile.
x-fleet-agent: &fleet-agent
  <<: *agent
  profiles: ["fleet"]

services:
  router:
    <<: *common
    command: ["/usr/local/bin/atoc", "router", "--listen", "tcp/0.0.0.0:7447"]
    environment:
      ATOC_WORLD: ${ATOC_WORLD:-default}
      RUST_LOG: ${RUST_LOG:-warn,zenoh=error}
      ATOC_LOG_FORMAT: ${ATOC_LOG_FORMAT:-text}
      # zenoh's REST API (README "REST"; `none` turns it off), on the container's IPv4.
      ATOC_REST_HTTP_PORT: "0.0.0.0:8000"
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "router", "--id", "router0",
             "--mode", "client", "--connect", "tcp/127.0.0.1:7447"]
    # The REST API on the host's loopback only: whoever reaches it may publish on any key.
    # ATOC_REST_HOST=0.0.0.0 opens it to the network; ATOC_REST_PORT moves it.
    ports: ["${ATOC_REST_HOST:-127.0.0.1}:${ATOC_REST_PORT:-8000}:8000"]
    # To join zenoh itself from the host (e.g. zenoh's tools): publish its port too.
    # ports: ["127.0.0.1:7447:7447"]

  node0:
    <<: *client
    # Each node has its camera (cam0, cam1) and its pool; the agents take either camera. The
    # cameras render their frames and detect the tags with AprilTag (docs/camera.md).
    command: ["/usr/local/bin/compute-node", "--node", "node0", "--camera-id", "cam0",
              "--camera-kind", "rendered"]
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "compute-node", "--id", "node0",
             "--mode", "client", "--connect", "tcp/router:7447"]

  node1:
    <<: *client
    command: ["/usr/local/bin/compute-node", "--node", "node1", "--camera-id", "cam1",
              "--camera-kind", "rendered"]
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "compute-node", "--id", "node1",
             "--mode", "client", "--connect", "tcp/router:7447"]

  agent:
    <<: *agent
    command: ["/usr/local/bin/agent", "--robot", "ugv0", "--placement", "remote_with_fallback",
              "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv0",
             "--mode", "client", "--connect", "tcp/router:7447"]

  world-sim:
    <<: *common
    environment:
      <<: *env
      RUST_LOG: ${ATOC_WORLD_SIM_LOG:-info,zenoh=error}
    # `--robots auto`: one simulated robot per agent live on the world when the chase
    # starts (ugv0, and ugv1…ugv9 with the fleet profile), once their set has settled (2 s).
    command: ["/usr/local/bin/world-sim", "--scenario", "thesis", "--robots", "auto",
              "--duration-s", "${ATOC_DURATION_S:-60}"]
    # Starts last, once every other service of the default profile is live: the chase
    # begins with the agent and both nodes connected.
    depends_on:
      router:
        condition: service_healthy
      node0:
        condition: service_healthy
      node1:
        condition: service_healthy
      agent:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "world-sim",
             "--id", "${ATOC_WORLD:-default}", "--mode", "client", "--connect", "tcp/router:7447"]

  # The fleet profile (`--profile fleet`): ugv1…ugv9 on the same two nodes. Their
  # healthchecks connect as the container's ATOC_MODE and ATOC_CONNECT say.
  ugv1:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv1", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv1"]}
  ugv2:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv2", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv2"]}
  ugv3:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv3", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv3"]}
  ugv4:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv4", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv4"]}
  ugv5:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv5", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv5"]}
  ugv6:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv6", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv6"]}
  ugv7:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv7", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv7"]}
  ugv8:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv8", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv8"]}
  ugv9:
    <<: *fleet-agent
    command: ["/usr/local/bin/agent", "--robot", "ugv9", "--placement", "remote_with_fallback", "--horizon", "${ATOC_HORIZON:-30}"]
    healthcheck: {<<: *health, test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv9"]}
