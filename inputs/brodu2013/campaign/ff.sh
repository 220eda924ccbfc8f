#!/bin/bash
# The main sweep by the verified fast-forward (issue 10, protocol item 1, verified at
# 21 deg: 19 of 22 steady observables of (b) within 2 sigma of (a) from the drop): the
# paper's settings started from each complete spc10-cal steady state of
# $RUNS/brodu2013-spc10cal, until steady again, then the 500 average. ANGLES=22,23,20
# by default, one after another on one core; each resumes where it stopped. WAIT as in
# chain.sh.
# PARTIAL=1 also starts from an unfinished spc10-cal point's newest checkpoint (its time
# and "unfinished" go into the point's start_source.json): (b) at 16 deg, whose spc10-cal
# run never became steady (KE 0.5-0.9 at t = 2383, below the paper settings' ~3), starts
# from it as the paper's robust direction, a lower energy than the final state's.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
# SRC: the sweep whose states (b) starts from; OUT: where (b) goes (ffdown.sh: the fast branch);
# BASE: channel.base of both (ffrough.sh: the random bumpy base)
SRC=${SRC:-$RUNS/brodu2013-spc10cal}
OUT=${OUT:-$RUNS/brodu2013-ff}
ANGLES=${ANGLES:-22,23,20}
# WAIT=POINT_DIR first waits for that point's complete.json (the run on the core it takes)
wait_for "${WAIT:-}"
for theta in ${ANGLES//,/ }; do
    [ -f "$SRC/theta_deg=$theta/complete.json" ] || [ -n "${PARTIAL:-}" ] || { echo "ff.sh: $SRC/theta_deg=$theta not complete: skipped"; continue; }
    echo "$(date -Is) theta_deg=$theta: (b) the paper's settings from $SRC/theta_deg=$theta"
    run_child nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml ${BASE:+--set channel.base=$BASE} \
        --set channel.theta_deg=16,21,22,23,20,17,19,18,15 --start-from "$SRC" --out "$OUT" \
        --only theta_deg=$theta --jobs 1 --quiet
done
