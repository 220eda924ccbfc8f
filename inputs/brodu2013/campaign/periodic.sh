#!/bin/bash
# Variant 1 of issue 10: periodic y without side walls, the paper's settings, in a small
# periodic cell as the paper's preliminary runs (Sec. IV A: theta_min ~ 6-7 deg there,
# against 14 with side walls). W = L = 10 D, holdup 4 (756 grains), each angle from the
# drop to its outcome (arrested after run.arrest_span, or steady). ANGLES=5,6,7,8,9 by
# default; one core. W=20 L=20 OUT=$RUNS/brodu2013-periodic-W20: the cell-size check;
# DURATION=100 stops each angle at t = 100 (flowing or not: a bracket of theta_min);
# SEED=7 OUT=$RUNS/brodu2013-periodic-seed7: another realisation of the drop.
# WAIT=POINT_DIR first waits for that point's complete.json.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for
RUNS=${RUNS:-/root/chute-runs}
wait_for "${WAIT:-}"
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml \
    --set channel.side_walls=false --set channel.W=${W:-10} --set channel.L=${L:-10} \
    --set channel.theta_deg=${ANGLES:-5,6,7,8,9} --set run.duration=${DURATION:-3000} \
    --set numerics.seed=${SEED:-2013} \
    --out "${OUT:-$RUNS/brodu2013-periodic}" --jobs 1 --quiet
