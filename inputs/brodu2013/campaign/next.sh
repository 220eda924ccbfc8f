#!/bin/bash
# What each verification point (16, 21 deg) runs once its calibrated spc10 run (the
# fast-forward candidate's cheap stage) is complete, on the core that run frees:
#   (a) the paper's settings from the drop: the main sweep's point, resumed, until
#       steady + 500 averaged (the reference);
#   (b) stage 2: the paper's settings from the spc10-cal final state until steady
#       again + 500 averaged.
# 21 deg runs (b) first: it reaches a steady state at the paper's settings in ~700
# sqrt(D/g) instead of (a)'s ~1,150 more, and (a) then verifies it. 16 deg runs (a)
# first: its spc10-cal run was decelerating (KE 5.2 -> 1.8 over t = 150-850), and (a)
# says whether the paper's settings do the same from the drop.
# SIGTERM to this script stops what runs (the runs checkpoint); running it again resumes.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
SRC=$RUNS/brodu2013-spc10cal
A=$RUNS/brodu2013
FF=$RUNS/brodu2013-ff
run_a() {
    echo "$(date -Is) theta_deg=$1: (a) paper settings from the drop, resumed"
    nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml \
        --set channel.theta_deg=16,21,13,14,18,23,20,15,17,19,22 \
        --out $A --only theta_deg=$1 --jobs 1 --quiet
}
run_b() {
    echo "$(date -Is) theta_deg=$1: (b) stage 2 from $SRC/theta_deg=$1"
    nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml \
        --set channel.theta_deg=16,21 --start-from $SRC --out $FF --only theta_deg=$1 --jobs 1 --quiet
}
chain() {  # chain THETA FIRST SECOND
    while [ ! -f $SRC/theta_deg=$1/complete.json ]; do sleep 60; done
    run_$2 $1 || return
    run_$3 $1 || return
    echo "$(date -Is) theta_deg=$1: chain done"
}
chain 21 b a & c21=$!
chain 16 a b & c16=$!
trap 'pkill -TERM -P $c21; pkill -TERM -P $c16; kill -TERM $c21 $c16 2>/dev/null; wait; exit 5' TERM INT
wait
