#!/usr/bin/env bash
# Makes a local Debian 12 base image for the container build when no registry is reachable:
# debootstrap (minbase) from the mirror apt is already configured with, then `podman import`.
# The image's apt is then given this machine's apt sources and Acquire options (suites such as
# updates and security, a snapshot mirror's validity settings), so that the image build gets
# the same package versions as the host: the .deb files setup.sh kept and the compiler cache
# of the host build are then reused, instead of every header differing by a point release.
# Prints the image name; its tag carries a hash of that configuration, and an existing image
# of that name is reused.
set -euo pipefail
apt_conf=$( { cat /etc/apt/sources.list /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list
              grep -h '^Acquire' /etc/apt/apt.conf.d/*; } 2>/dev/null | sha256sum | cut -c1-10 || true)
IMAGE="${1:-localhost/tessera-base:bookworm-$apt_conf}"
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
# This machine's apt configuration (sources and Acquire options only) replaces debootstrap's.
rm -f "$root/etc/apt/sources.list"
[ -f /etc/apt/sources.list ] && cp /etc/apt/sources.list "$root/etc/apt/"
cp /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list "$root/etc/apt/sources.list.d/" 2>/dev/null || true
grep -l '^Acquire' /etc/apt/apt.conf.d/* 2>/dev/null | xargs -r cp -t "$root/etc/apt/apt.conf.d/"
tar -C "$root" -c . | podman import - "$IMAGE" >/dev/null
echo "$IMAGE"
