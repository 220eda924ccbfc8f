#!/usr/bin/env bash
# Stop the daemons tests/scripts/slurm_up.sh STATE_DIR started (by their pid files only).
set -uo pipefail
state=${1:?usage: slurm_down.sh STATE_DIR}

stop() {  # pid file, name: TERM, wait up to 10 s, then KILL
    local pidfile=$1 name=$2 pid
    [ -s "$pidfile" ] || return 0
    pid=$(cat "$pidfile")
    kill -0 "$pid" 2>/dev/null || return 0
    kill "$pid" 2>/dev/null
    for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.2; done
    echo "slurm_down: $name ($pid) ignored TERM; killing" >&2
    kill -9 "$pid" 2>/dev/null
}

# first end every job of this cluster, so that no job step outlives its daemons
if [ -s "$state/slurm.conf" ] && [ -s "$state/slurmctld.pid" ] && kill -0 "$(cat "$state/slurmctld.pid")" 2>/dev/null; then
    export SLURM_CONF="$state/slurm.conf"
    scancel --user="$(id -un)" 2>/dev/null
    for _ in $(seq 1 120); do
        [ -z "$(squeue -h 2>/dev/null)" ] && break
        sleep 0.5
    done
fi

stop "$state/slurmd.pid" slurmd
stop "$state/slurmctld.pid" slurmctld
stop "$state/munge/munged.pid" munged
exit 0
