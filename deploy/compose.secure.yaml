# The chase over mutual TLS, with the router's access control (docs/security.md): an
# overlay of compose.yaml. From a clone:
#
#   deploy/build-images.sh
#   docker-compose -f deploy/compose.yaml -f deploy/compose.secure.yaml run --rm certs
#   docker-compose -f deploy/compose.yaml -f deploy/compose.secure.yaml up --exit-code-from world-sim
#
# (`--profile fleet` works as with compose.yaml alone.) The one-shot service `certs` (profile
# `certs`, so that `up` does not start it: `--exit-code-from` stops everything when any
# container exits) runs `atoc certs` into the volume `certs`: a CA, one certificate per service
# (ugv0…ugv9, node0 and node1, world-sim, an observer, the router) and the router's access
# control `acl.json5`. Every service then shows its own certificate; the router admits only
# certificates of that CA and lets each do what its role may (`agent.ugv0` puts
# `ugv/ugv0/cmd`, never another robot's). `down -v` removes the volume; `run --rm certs` then makes new
# certificates (without it, it keeps the ones it has). The router's REST API is off here: it would bypass the access
# control.
#
# Settings: as compose.yaml (ATOC_WORLD also names the world the access control grants).

x-tls-env: &tls-env
  ATOC_CONNECT: tls/router:7447
  ATOC_TLS_CA: /var/lib/atoc/certs/ca.pem

x-secure-client: &secure-client
  volumes:
    - certs:/var/lib/atoc/certs:ro

services:
  certs:
    image: ${ATOC_IMAGE:-atoc:local}
    restart: "no"
    profiles: ["certs"]
    command: ["/usr/local/bin/atoc", "certs", "--out", "/var/lib/atoc/certs", "--if-missing",
              "--world", "${ATOC_WORLD:-default}",
              "--robots", "ugv0,ugv1,ugv2,ugv3,ugv4,ugv5,ugv6,ugv7,ugv8,ugv9",
              "--nodes", "node0:cam0,node1:cam1", "--observers", "observer",
              "--router-names", "router,localhost,127.0.0.1"]
    volumes:
      - certs:/var/lib/atoc/certs

  router:
    <<: *secure-client
    command: ["/usr/local/bin/atoc", "router", "--listen", "tls/0.0.0.0:7447",
              "--acl", "/var/lib/atoc/certs/acl.json5"]
    environment:
      ATOC_TLS_CA: /var/lib/atoc/certs/ca.pem
      ATOC_TLS_CERT: /var/lib/atoc/certs/router.pem
      ATOC_TLS_KEY: /var/lib/atoc/certs/router.key
      ATOC_REST_HTTP_PORT: "none"
    healthcheck:
      # As the observer: the router's own certificate is no subject of its access control.
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "router", "--id", "router0",
             "--mode", "client", "--connect", "tls/localhost:7447",
             "--tls-cert", "/var/lib/atoc/certs/observer.observer.pem",
             "--tls-key", "/var/lib/atoc/certs/observer.observer.key"]

  node0:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/compute-node.node0.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/compute-node.node0.key}
    healthcheck:
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "compute-node", "--id", "node0"]

  node1:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/compute-node.node1.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/compute-node.node1.key}
    healthcheck:
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "compute-node", "--id", "node1"]

  agent:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv0.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv0.key}
    healthcheck:
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "agent", "--id", "ugv0"]

  world-sim:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/world-sim.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/world-sim.key}
    healthcheck:
      test: ["CMD", "/usr/local/bin/atoc", "health", "--role", "world-sim", "--id", "${ATOC_WORLD:-default}"]

  # The fleet profile's robots, each with its own certificate.
  ugv1:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv1.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv1.key}
  ugv2:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv2.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv2.key}
  ugv3:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv3.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv3.key}
  ugv4:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv4.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv4.key}
  ugv5:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv5.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv5.key}
  ugv6:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv6.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv6.key}
  ugv7:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv7.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv7.key}
  ugv8:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv8.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv8.key}
  ugv9:
    <<: *secure-client
    environment: {<<: *tls-env, ATOC_TLS_CERT: /var/lib/atoc/certs/agent.ugv9.pem, ATOC_TLS_KEY: /var/lib/atoc/certs/agent.ugv9.key}

volumes:
  certs: {}
