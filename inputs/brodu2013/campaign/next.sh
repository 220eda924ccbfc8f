#!/bin/bash
# What each verification point (16, 21 deg) runs once its calibrated spc10 run (the
# fast-forward candidate's cheap stage) is complete, on the core that run frees:
#   1. (a) the paper's settings from the drop: the main sweep's point, resumed, until
#      steady + 500 averaged (the reference);
#   2. (b) stage 2: the paper's settings from the spc10-cal final state until steady
#      again + 500 averaged.
# SIGTERM to this script stops what runs (the runs checkpoint); running it again resumes.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
SRC=$RUNS/brodu2013-spc10cal
A=$RUNS/brodu2013
FF=$RUNS/brodu2013-ff
chain() {
    local pt=theta_deg=$1
    while [ ! -f $SRC/$pt/complete.json ]; do sleep 60; done
    if [ ! -f $A/$pt/complete.json ]; then
        echo "$(date -Is) $pt: (a) paper settings from the drop, resumed"
        nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml \
            --set channel.theta_deg=16,21,13,14,18,23,20,15,17,19,22 \
            --out $A --only $pt --jobs 1 --quiet || return
    fi
    echo "$(date -Is) $pt: (b) stage 2 from $SRC/$pt"
    nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml \
        --set channel.theta_deg=16,21 --start-from $SRC --out $FF --only $pt --jobs 1 --quiet
    echo "$(date -Is) $pt: chain done"
}
chain 21 & c21=$!
chain 16 & c16=$!
trap 'pkill -TERM -P $c21; pkill -TERM -P $c16; kill -TERM $c21 $c16 2>/dev/null; wait; exit 5' TERM INT
wait
