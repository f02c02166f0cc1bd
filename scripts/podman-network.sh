#!/usr/bin/env bash
# Makes containers on a podman network resolve each other's names (the container tests and
# deploy/compose.yaml need it: workers reach the coordinator by name). Run by
# scripts/setup.sh (test mode) as root, after netavark and aardvark-dns are installed.
#
# Debian 12's podman 4.3 decides its network backend the first time it runs: netavark if
# that is installed then, else CNI, and keeps the choice in its storage for good. Installed
# with --no-install-recommends, podman comes without netavark and without CNI's dnsname
# plugin, so it settles on CNI without name resolution. We use netavark + aardvark-dns,
# podman's own default since 4.0 (CNI is deprecated and gone in podman 5; the dnsname
# plugin is archived and starts a dnsmasq per network), and tell podman so explicitly in a
# containers.conf drop-in, which overrides the stored choice.
#
# Switching backends hides the networks of the old one, and a container running on one
# cannot be torn down by the new one. So the switch happens only when no container runs and
# every container that exists is one of Tessera's test containers; those, and the networks
# Tessera's tests create (names beginning with "tessera-"), are removed first. Anything else
# is left alone and the switch is not made: the reason is printed and the container tests
# then fail with it. Exit 0 in every such case: the rest of the set-up does not depend on it.
set -euo pipefail
CONF_DIR=/etc/containers/containers.conf.d
CONF="$CONF_DIR/50-tessera-netavark.conf"
say() { echo "podman-network: $*"; }

command -v podman >/dev/null || { say "podman is not installed"; exit 0; }
for b in netavark aardvark-dns; do
  [ -x "/usr/lib/podman/$b" ] || { say "/usr/lib/podman/$b is missing (package $b)"; exit 0; }
done
if ! info=$(podman info --format '{{.Host.NetworkBackend}}' 2>&1); then
  say "podman cannot run here, nothing configured: $(echo "$info" | tail -1)"
  exit 0
fi
if [ "$info" = netavark ]; then
  say "podman uses netavark (container names resolve on its networks)"
  exit 0
fi

# Tessera's test containers: the names the container tests give (run.sh, compose.sh with
# its project label, kube-play.sh's pods), for leftovers of a run that was killed.
ours() { [[ "$1" =~ ^(coord|worker[0-9]+)-r[0-9]+$|^tessera-|^dnsprobe-[0-9]+$ ]]; }
running=$(podman ps -q)
if [ -n "$running" ]; then
  say "$(echo "$running" | wc -l) container(s) running: podman stays on $info, whose networks do not"
  say "resolve container names. Stop them, then run scripts/podman-network.sh (as root) again."
  exit 0
fi
foreign=()
while read -r name; do
  [ -n "$name" ] || continue
  ours "$name" || foreign+=("$name")
done < <(podman ps -a --format '{{.Names}}')
if [ ${#foreign[@]} -gt 0 ]; then
  say "containers not made by Tessera exist (${foreign[*]}): switching podman from $info to"
  say "netavark would strand their networks, so it stays on $info without name resolution."
  say "Remove or recreate them after the switch yourself, then run scripts/podman-network.sh again."
  exit 0
fi
while read -r name; do
  [ -n "$name" ] || continue
  podman rm -f "$name" >/dev/null && say "removed test container $name"
done < <(podman ps -a --format '{{.Names}}')
podman pod ps -q --filter name=tessera- | xargs -r podman pod rm -f >/dev/null
while read -r net; do
  [[ "$net" == tessera-* ]] || continue
  podman --network-backend "$info" network rm -f "$net" >/dev/null && say "removed test network $net ($info)"
done < <(podman --network-backend "$info" network ls --format '{{.Name}}')

mkdir -p "$CONF_DIR"
cat > "$CONF" <<'EOF'
# Written by Tessera's scripts/podman-network.sh: netavark + aardvark-dns, so that containers
# on a podman network resolve each other's names (podman otherwise keeps the CNI backend it
# chose when it first ran without netavark).
[network]
network_backend = "netavark"
EOF
now=$(podman info --format '{{.Host.NetworkBackend}}')
if [ "$now" != netavark ]; then
  say "wrote $CONF but podman still reports '$now'"; exit 1
fi
say "podman switched from $info to netavark ($CONF)"
