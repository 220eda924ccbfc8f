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

stop "$state/slurmd.pid" slurmd
stop "$state/slurmctld.pid" slurmctld
stop "$state/munge/munged.pid" munged
exit 0
