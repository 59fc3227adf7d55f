#!/bin/sh
# `redis-server ARGS` runs without a configuration file, in /data, with protected mode off unless ARGS say.
set -eu
if [ "${1:-}" = "redis-server" ]; then
  shift
  case " $* " in
    *" --protected-mode "*) exec redis-server "$@" ;;
    *) exec redis-server --protected-mode no "$@" ;;
  esac
fi
exec "$@"
