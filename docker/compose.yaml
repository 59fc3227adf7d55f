# Distributed mode: the API, two Celery workers, PostgreSQL and Redis; rasters and results on a shared volume.
#   docker compose -f docker/compose.yaml up --build --scale worker=2
# Embedded mode needs none of this: `docker run -p 8000:8000 -v ergosar-data:/data ergosar`.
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
    image: ergosar:latest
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
    image: ergosar:latest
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
      replicas: 2
    healthcheck:
      disable: true
    stop_grace_period: 30s
    restart: unless-stopped

  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: ergosar
      POSTGRES_DB: ergosar
      POSTGRES_HOST_AUTH_METHOD: trust  # private network only; set a password for anything else
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "ergosar"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

volumes:
  data:
  pgdata:
  redisdata:
