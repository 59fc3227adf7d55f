#!/usr/bin/env bash
# Make the Debian base image the Dockerfiles start FROM, locally, when podman does not have it yet.
#
# No image registry is reachable on the machines this project is built on, so the base is made from
# Debian's own packages with debootstrap and tagged with the name the Dockerfiles use. The debootstrap root
# is cached outside the repository (${XDG_CACHE_HOME:-$HOME/.cache}/ergosar-container) so that a second run
# only re-imports it. Needs podman, runc and debootstrap; as root it installs the missing ones with apt-get.
#
#   docker/base-image.sh                 # make docker.io/library/debian:bookworm-slim if missing
#   BASE_IMAGE=... SUITE=trixie docker/base-image.sh
#   docker/base-image.sh --force         # re-import even if the image exists
set -euo pipefail

BASE_IMAGE=${BASE_IMAGE:-docker.io/library/debian:bookworm-slim}
SUITE=${SUITE:-bookworm}
MIRROR=${MIRROR:-http://deb.debian.org/debian}
CACHE=${XDG_CACHE_HOME:-$HOME/.cache}/ergosar-container
ROOTFS=$CACHE/rootfs-$SUITE
FORCE=0
[ "${1:-}" = "--force" ] && FORCE=1

missing=()
for tool in podman runc debootstrap; do
  command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "base-image: installing ${missing[*]} with apt-get"
    # wait for another apt run (up to 10 min) rather than fail on its lock
    apt-get -o DPkg::Lock::Timeout=600 update -q
    DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -q podman runc debootstrap
  else
    echo "base-image: missing ${missing[*]}; install them (Debian: apt-get install podman runc debootstrap)" >&2
    exit 1
  fi
fi

if [ "$FORCE" -eq 0 ] && podman image exists "$BASE_IMAGE"; then
  echo "base-image: $BASE_IMAGE present"
  exit 0
fi

if [ ! -f "$ROOTFS/.ergosar-complete" ]; then
  echo "base-image: debootstrap $SUITE into $ROOTFS (a minute or two, once)"
  rm -rf "$ROOTFS.partial"
  mkdir -p "$CACHE"
  debootstrap --variant=minbase "$SUITE" "$ROOTFS.partial" "$MIRROR"
  rm -rf "$ROOTFS"
  mv "$ROOTFS.partial" "$ROOTFS"
  touch "$ROOTFS/.ergosar-complete"
fi

# What Debian's own slim images set: the release, its updates and the security archive; apt keeps no caches
# and fetches no translations; dpkg installs no documentation. Written at every import, so that a root cached
# before a change here gets it too.
rm -f "$ROOTFS/etc/apt/sources.list"
mkdir -p "$ROOTFS/etc/apt/sources.list.d" "$ROOTFS/etc/apt/apt.conf.d" "$ROOTFS/etc/dpkg/dpkg.cfg.d"
cat > "$ROOTFS/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: $MIRROR
Suites: $SUITE $SUITE-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: ${MIRROR%/debian}/debian-security
Suites: $SUITE-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
clean='rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true'
cat > "$ROOTFS/etc/apt/apt.conf.d/docker-clean" <<EOF
DPkg::Post-Invoke { "$clean"; };
APT::Update::Post-Invoke { "$clean"; };
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
EOF
echo 'Acquire::Languages "none";' > "$ROOTFS/etc/apt/apt.conf.d/docker-no-languages"
echo 'Acquire::GzipIndexes "true";' > "$ROOTFS/etc/apt/apt.conf.d/docker-gzip-indexes"
echo 'APT::AutoRemove::SuggestsImportant "false";' > "$ROOTFS/etc/apt/apt.conf.d/docker-autoremove-suggests"
cat > "$ROOTFS/etc/dpkg/dpkg.cfg.d/docker" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/groff/*
path-exclude /usr/share/info/*
path-exclude /usr/share/lintian/*
path-exclude /usr/share/linda/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
EOF
rm -rf "$ROOTFS"/var/lib/apt/lists/* "$ROOTFS"/var/cache/apt/*.bin "$ROOTFS"/var/cache/apt/archives/*.deb \
  "$ROOTFS"/var/log/*.log "$ROOTFS"/var/log/apt/*

echo "base-image: importing $ROOTFS as $BASE_IMAGE"
tar -C "$ROOTFS" --exclude=./.ergosar-complete -c . | podman import \
  --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
  --change 'CMD ["bash"]' - "$BASE_IMAGE"
podman image exists "$BASE_IMAGE"
