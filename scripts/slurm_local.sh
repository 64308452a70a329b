#!/usr/bin/env bash
# A real single-node Slurm on this machine, for `orthotact sweep --backend slurm` and its test:
# Debian's slurm-wlm with munge, a controller and one compute node (this host, its cores and
# memory), configured in a folder of its own and started as root. Nothing outside that folder is
# configured (munge's key is the package's).
#
#   scripts/slurm_local.sh start    # installs slurm-wlm and munge when missing, starts munged,
#                                   # slurmctld and slurmd, waits until the node is idle
#   scripts/slurm_local.sh env      # prints `export SLURM_CONF=…` for sbatch, squeue, sacct
#   scripts/slurm_local.sh stop     # stops the daemons this script started
#
# DIR (default /tmp/orthotact-slurm) holds slurm.conf, the daemons' state, logs and pid files.
set -euo pipefail
dir="${DIR:-/tmp/orthotact-slurm}"
conf="$dir/slurm.conf"
say() { echo "slurm_local: $*" >&2; }

install() {
    local missing=()
    for tool in munged slurmctld slurmd sbatch; do
        command -v "$tool" >/dev/null || missing+=("$tool")
    done
    ((${#missing[@]} == 0)) && return 0
    if [[ $(id -u) -ne 0 ]]; then
        say "missing ${missing[*]}: install with 'sudo apt-get install slurm-wlm munge'"
        exit 1
    fi
    say "installing slurm-wlm and munge with apt-get"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
}

configure() {
    local host cpus mem
    host="$(hostname -s)"
    cpus="$(nproc)"
    # Slurm's memory in MB, a little under the machine's so the node registers.
    mem="$(awk '/MemTotal/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)"
    mkdir -p "$dir/state" "$dir/spool" "$dir/logs"
    cat >"$conf" <<EOF
# Written by scripts/slurm_local.sh: one controller and one node, this host.
ClusterName=orthotact
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
SlurmctldPort=${SLURMCTLD_PORT:-6817}
SlurmdPort=${SLURMD_PORT:-6818}
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/logs/slurmctld.log
SlurmdLogFile=$dir/logs/slurmd.log
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
DefMemPerCPU=1024
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
}

running() {
    local pid="$dir/$1.pid"
    [[ -f "$pid" ]] && kill -0 "$(cat "$pid")" 2>/dev/null
}

start() {
    if [[ $(id -u) -ne 0 ]]; then
        say "start needs root (the daemons run as root on this machine)"
        exit 1
    fi
    install
    configure
    export SLURM_CONF="$conf"
    if ! pgrep -x munged >/dev/null; then
        mkdir -p /run/munge
        chown munge:munge /run/munge 2>/dev/null || true
        # As the package's user when there is one; --force lets it run in a container.
        if id munge >/dev/null 2>&1; then
            runuser -u munge -- munged --force </dev/null >/dev/null 2>&1
        else
            munged --force </dev/null >/dev/null 2>&1
        fi
    fi
    # Their output goes to their logs; none holds the caller's pipes open.
    running slurmctld || slurmctld -f "$conf" </dev/null >/dev/null 2>&1
    running slurmd || slurmd -f "$conf" </dev/null >/dev/null 2>&1
    # The node registers within seconds; wait for it to take jobs.
    for _ in $(seq 1 60); do
        if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
            say "ready: $(sinfo -h -o '%N %c cores %m MB %T')"
            return 0
        fi
        sleep 0.5
    done
    say "the node did not come up; logs in $dir/logs"
    tail -n 20 "$dir/logs/slurmctld.log" "$dir/logs/slurmd.log" >&2 || true
    exit 1
}

stop() {
    for daemon in slurmd slurmctld; do
        if running "$daemon"; then
            kill "$(cat "$dir/$daemon.pid")" || true
        fi
    done
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    env) echo "export SLURM_CONF=$conf" ;;
    *)
        say "usage: $0 start|stop|env"
        exit 2
        ;;
esac
