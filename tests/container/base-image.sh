#!/usr/bin/env bash
# Makes a local Debian 12 base image where no registry is reachable: a minimal bookworm
# (mmdebstrap --variant=minbase: essential packages and apt, nothing else) from the package
# sources this machine's apt is configured with, then `podman import`. The image keeps those
# sources and the one-line Acquire options (a snapshot mirror's validity settings, for
# example), so that builds in it get the same package versions as the host: the .deb files
# setup.sh kept are then reused, and the host's binaries find the libraries they were built
# against. The container tests and scripts/rehearse.sh start from it.
# Prints the image name; its tag carries a hash of that configuration, and an existing image
# of that name is reused.
set -euo pipefail
sources=()
for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list /etc/apt/sources.list.d/*.sources; do
  [ -s "$f" ] && grep -qE '^(deb |URIs:)' "$f" && sources+=("$f")
done
[ ${#sources[@]} -gt 0 ] || { echo "base-image: no package source in the apt configuration" >&2; exit 1; }
# Only single-line Acquire options: multi-line blocks (appstream's index targets) would make
# every apt-get update in the image fetch metadata nothing here uses.
opts=$(grep -hE '^Acquire::[A-Za-z:-]+ +"[^"]*";' /etc/apt/apt.conf.d/* 2>/dev/null || true)
apt_conf=$( { cat "${sources[@]}"; echo "$opts"; } | sha256sum | cut -c1-10)
IMAGE="${1:-localhost/tessera-base:bookworm-$apt_conf}"
if podman image exists "$IMAGE"; then echo "$IMAGE"; exit 0; fi
command -v mmdebstrap >/dev/null || { echo "base-image: mmdebstrap is not installed (scripts/setup.sh installs it)" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
printf '%s\n' "$opts" > "$work/acquire.conf"
echo "base-image: mmdebstrap bookworm (minbase)" >&2
# force-unsafe-io: dpkg skips its fsyncs while unpacking, as in Debian's official container
# images (an image build that dies is simply built again).
mmdebstrap --variant=minbase --dpkgopt=force-unsafe-io --aptopt="$work/acquire.conf" \
  bookworm "$work/root.tar" "${sources[@]}" >"$work/log" 2>&1 \
  || { tail -20 "$work/log" >&2; exit 1; }
podman import -q "$work/root.tar" "$IMAGE" >/dev/null
echo "$IMAGE"
