# Redis from Debian's packages, for docker/compose.yaml where no image registry is reachable. Like the
# official redis image: `redis-server` in /data (the append-only file goes there), protected mode off, so that
# the other containers of the compose network can connect. Swap in `image: redis:7` where a registry is reachable.
ARG BASE_IMAGE=debian:bookworm-slim
FROM ${BASE_IMAGE}

ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update \
 && apt-get install -y --no-install-recommends redis-server \
 && rm -rf /var/lib/apt/lists/* \
 && mkdir -p /data && chown redis:redis /data

COPY --chmod=755 redis-entrypoint.sh /usr/local/bin/redis-entrypoint.sh
USER redis
WORKDIR /data
VOLUME ["/data"]
EXPOSE 6379
HEALTHCHECK --interval=5s --timeout=3s --retries=20 CMD redis-cli ping
ENTRYPOINT ["redis-entrypoint.sh"]
CMD ["redis-server"]
