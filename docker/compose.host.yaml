# compose.yaml's stack on the host's network namespace, every service on 127.0.0.1 at a port of one's
# choice, so that it runs beside a machine's own PostgreSQL (5432) and Redis (6379) and all traffic stays
# on loopback. tests/service/test_container.py runs it this way:
#   ERGOSAR_API_PORT=18000 ERGOSAR_PG_PORT=15432 ERGOSAR_REDIS_PORT=16379 \
#     podman-compose -f docker/compose.yaml -f docker/compose.host.yaml up -d
# Nothing restarts by itself here: a container killed in a test stays down.
services:
  api:
    network_mode: host
    ports: !reset []
    environment:
      ERGOSAR_DATABASE_URL: postgresql://ergosar@127.0.0.1:${ERGOSAR_PG_PORT:-15432}/ergosar
      ERGOSAR_BROKER_URL: redis://127.0.0.1:${ERGOSAR_REDIS_PORT:-16379}/0
      HOST: 127.0.0.1
      PORT: ${ERGOSAR_API_PORT:-18000}
    restart: "no"

  worker:
    network_mode: host
    environment:
      ERGOSAR_DATABASE_URL: postgresql://ergosar@127.0.0.1:${ERGOSAR_PG_PORT:-15432}/ergosar
      ERGOSAR_BROKER_URL: redis://127.0.0.1:${ERGOSAR_REDIS_PORT:-16379}/0
    restart: "no"

  postgres:
    network_mode: host
    environment:
      PGPORT: ${ERGOSAR_PG_PORT:-15432}
    command: ["postgres", "-c", "listen_addresses=127.0.0.1"]
    restart: "no"

  redis:
    network_mode: host
    environment:
      REDIS_PORT: ${ERGOSAR_REDIS_PORT:-16379}  # for compose.yaml's health check
    command: ["redis-server", "--appendonly", "yes", "--bind", "127.0.0.1", "--port", "${ERGOSAR_REDIS_PORT:-16379}"]
    restart: "no"
