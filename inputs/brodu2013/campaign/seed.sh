#!/bin/bash
# Issue 10, protocol item 1: a second realisation of the reference scene (the paper says
# its results do not depend on the seed): the same scene from the drop with another seed
# (numerics.seed=$SEED, default 7; the reference is 2013), at ANGLES (default 16) to its
# outcome and 500 average. LEVEL=spc10-cal (default) runs the calibrated cheap level
# (cal.sh), whose 2013 realisation is brodu2013-spc10cal; LEVEL=paper the paper's
# settings (beside brodu2013). WAIT=POINT_DIR first waits for that point's complete.json.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
SEED=${SEED:-7}
LEVEL=${LEVEL:-spc10-cal}
case "$LEVEL" in
    spc10-cal) source inputs/brodu2013/campaign/cal.sh; OUT=${OUT:-$RUNS/brodu2013-spc10cal-seed$SEED} ;;
    paper) CAL=(); OUT=${OUT:-$RUNS/brodu2013-seed$SEED} ;;
    *) echo "seed.sh: LEVEL=$LEVEL: use spc10-cal or paper" >&2; exit 2 ;;
esac
wait_for "${WAIT:-}"
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml "${CAL[@]}" \
    --set numerics.seed=$SEED --set channel.theta_deg=${ANGLES:-16} \
    --out "$OUT" --jobs 1 --quiet
