# Sourced by the container tests: a containers.conf that works in this sandbox. runc, since
# crun refuses this kernel's hybrid cgroups; ulimits no higher than the ones we have, since
# the sandbox cannot raise them.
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
export CONTAINERS_CONF="$_tessera_conf_dir/containers.conf"
