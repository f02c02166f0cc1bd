# Sourced by the container tests: a containers.conf that works in this sandbox. runc, since
# crun refuses this kernel's hybrid cgroups; ulimits no higher than the ones we have, since
# the sandbox cannot raise them. CONTAINERS_CONF replaces the system's containers.conf files
# (podman 4.3 reads no other then), so the network backend the system chose is carried over
# (netavark, set by scripts/podman-network.sh): without it podman would fall back to the
# backend stored when it first ran.
_tessera_backend=$(podman info --format '{{.Host.NetworkBackend}}' 2>/dev/null || true)
_tessera_conf_dir=$(mktemp -d)
_n=$(ulimit -Hn); _p=$(ulimit -Hu)
[ "$_n" = unlimited ] && _n=1048576
[ "$_p" = unlimited ] && _p=1048576
[ "$_n" -gt 4096 ] && _n=4096
[ "$_p" -gt 4096 ] && _p=4096
cat > "$_tessera_conf_dir/containers.conf" <<CONF
[containers]
default_ulimits = ["nofile=$_n:$_n", "nproc=$_p:$_p"]
[engine]
runtime = "runc"
CONF
[ -n "$_tessera_backend" ] && printf '[network]\nnetwork_backend = "%s"\n' "$_tessera_backend" \
  >> "$_tessera_conf_dir/containers.conf"
export CONTAINERS_CONF="$_tessera_conf_dir/containers.conf"
