#!/bin/bash
# On a free core (stop spc10cal.sh first, or wait for it: WAIT=1 waits for its 16 deg point):
# 1. a second 500 sqrt(D/g) average of the spc10-cal 21 deg steady state, as 5 windows of
#    100 (its own run has one window of 500, so no block error): the state goes on at
#    the same level from its final state, every window counted as steady (--steady-since 0);
#    it measures the averaging-time noise and gives the level's steady observables errors;
# 2. then the 22 deg spc10-cal point from the drop (the angle-continuation reference).
# SIGTERM stops what runs (it checkpoints); running it again resumes.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
[ -n "${WAIT:-}" ] && wait_for "$RUNS/brodu2013-spc10cal/theta_deg=16"
out=$RUNS/brodu2013-spc10cal-avg/theta_deg=21
mkdir -p "$(dirname "$out")"
if [ ! -f "$out/complete.json" ]; then
    echo "$(date -Is) spc10-cal 21 deg: second average from $RUNS/brodu2013-spc10cal/theta_deg=21"
    run_child nice -n 5 .venv/bin/chute run inputs/brodu2013/reference.toml --set channel.theta_deg=21 "${CAL[@]}" \
        --set run.until=time --set run.duration=500 --set sampling.window=100 --steady-since 0 \
        --start-from results/brodu2013-spc10cal/theta_deg=21/state.npz --out "$out" --resume --quiet
fi
echo "$(date -Is) spc10-cal 22 deg from the drop"
run_child nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.theta_deg=22,23 "${CAL[@]}" \
    --only theta_deg=22 --out "$RUNS/brodu2013-spc10cal-drop" --jobs 1 --quiet
