#!/usr/bin/env bash
# Prints the Debian packages that hold the shared libraries BINARY links, one per line: what
# its runtime image must install. Derived from the binary rather than kept by hand, so that
# the image never lacks a library nor carries one it does not load. Run where BINARY was built
# (the image's build stage, or the test suite's host), on Debian 12.
#
# usage: deploy/runtime-packages.sh BINARY
set -euo pipefail
bin=$1
[ -x "$bin" ] || { echo "runtime-packages: $bin is not an executable" >&2; exit 1; }
missing=$(ldd "$bin" | awk '/not found/{print $1}')
[ -z "$missing" ] || { echo "runtime-packages: $bin needs libraries not found here: $missing" >&2; exit 1; }
mapfile -t libs < <(ldd "$bin" | awk '/=> \//{print $3}' | xargs -r realpath)
# Debian 12 merges /lib into /usr/lib, and dpkg knows a library by the path its package ships,
# which may be either: ask for both in one call (dpkg -S reads its whole database each time).
owners=$(dpkg -S "${libs[@]}" "${libs[@]#/usr}" 2>/dev/null || true)
owned=$(sed 's/^[^ ]*: //' <<<"$owners")
for l in "${libs[@]}"; do
  # A library no package owns (a local build) cannot be installed in an image.
  grep -qxF -e "$l" -e "${l#/usr}" <<<"$owned" \
    || { echo "runtime-packages: no package owns $l" >&2; exit 1; }
done
cut -d: -f1 <<<"$owners" | sort -u
