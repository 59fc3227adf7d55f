# Distributed mode: the API, two Celery workers, PostgreSQL and Redis; rasters and results on a shared volume.
#   docker compose -f docker/compose.yaml up -d --build        # or: podman-compose -f docker/compose.yaml up -d
# PostgreSQL and Redis are built from Debian's packages (docker/postgres.Dockerfile, docker/redis.Dockerfile),
# so the whole stack builds without an image registry but Debian's base image; where a registry is reachable,
# ERGOSAR_POSTGRES_IMAGE=postgres:16 and ERGOSAR_REDIS_IMAGE=redis:7 take the official images (same variables).
# Embedded mode needs none of this: `docker run -p 8000:8000 -v ergosar-data:/data ergosar`.
# docker/compose.host.yaml runs the same stack on the host's network with ports of one's choice (make test-container).
name: ergosar

x-ergosar-env: &ergosar-env
  ERGOSAR_DATABASE_URL: postgresql://ergosar@postgres:5432/ergosar
  ERGOSAR_BROKER_URL: redis://redis:6379/0
  ERGOSAR_DATA_DIR: /data
  # ERGOSAR_API_KEYS: "change-me,another-key"

services:
  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: ${ERGOSAR_IMAGE:-ergosar:latest}
    environment: *ergosar-env
    ports:
      - "8000:8000"
    volumes:
      - data:/data
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    restart: unless-stopped

  worker:
    image: ${ERGOSAR_IMAGE:-ergosar:latest}
    command: ["ergosar", "worker", "--concurrency", "1"]
    environment: *ergosar-env
    volumes:
      - data:/data
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
      api:
        condition: service_started
    deploy:
      mode: replicated
      replicas: 2
    healthcheck:
      disable: true
    stop_grace_period: 30s
    restart: unless-stopped

  postgres:
    build:
      context: .
      dockerfile: postgres.Dockerfile
    image: ${ERGOSAR_POSTGRES_IMAGE:-ergosar-postgres:15}
    environment:
      POSTGRES_USER: ergosar
      POSTGRES_DB: ergosar
      POSTGRES_HOST_AUTH_METHOD: trust  # private network only; set POSTGRES_PASSWORD for anything else
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "ergosar", "-h", "127.0.0.1"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    build:
      context: .
      dockerfile: redis.Dockerfile
    image: ${ERGOSAR_REDIS_IMAGE:-ergosar-redis:7}
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD-SHELL", "redis-cli -p \"$${REDIS_PORT:-6379}\" ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

volumes:
  data:
  pgdata:
  redisdata:
