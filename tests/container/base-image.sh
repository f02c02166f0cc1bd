#!/usr/bin/env bash
# Makes a local Debian 12 base image for the container build when no registry is reachable:
# debootstrap (minbase) from the mirror apt is already configured with, then `podman import`.
# Prints the image name. Reuses an existing image of that name.
set -euo pipefail
IMAGE="${1:-localhost/tessera-base:bookworm}"
if podman image exists "$IMAGE"; then echo "$IMAGE"; exit 0; fi

# The mirror is read from this machine's apt configuration, never written down anywhere.
mirror=""
for f in /etc/apt/sources.list.d/*.sources; do
  [ -f "$f" ] || continue
  mirror=$(awk '/^URIs:/{print $2; exit}' "$f")
  [ -n "$mirror" ] && break
done
if [ -z "$mirror" ] && [ -f /etc/apt/sources.list ]; then
  mirror=$(awk '$1=="deb"{for(i=2;i<=NF;i++) if($i ~ /^https?:/){print $i; exit}}' /etc/apt/sources.list)
fi
[ -n "$mirror" ] || { echo "base-image: no Debian mirror found in the apt configuration" >&2; exit 1; }

root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
echo "base-image: debootstrap bookworm into $root" >&2
debootstrap --variant=minbase bookworm "$root" "$mirror" >"$root.log" 2>&1 \
  || { tail -20 "$root.log" >&2; exit 1; }
rm -f "$root.log"
tar -C "$root" -c . | podman import - "$IMAGE" >/dev/null
echo "$IMAGE"
