#!/bin/bash
# The main sweep at the calibrated spc10 level by angle continuation
# (issue 10, protocol item 2, measured at 22 deg: the same steady state as from the drop in
# 229 instead of 520 sqrt(D/g)): each angle starts from the steady state of the one below
# (`--chain`; complete points are skipped). Needs $RUNS/brodu2013-spc10cal/theta_deg=22
# complete (continuation.sh). ANGLES=21,20,19 runs downward from 21 (from above: check
# against the drop, the paper suspects hysteresis there).
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
CAL=(--set numerics.dt=none --set numerics.steps_per_contact=10
     --set material.grain_grain.dashpot_e_n=0.9585480946 --set material.grain_grain.dashpot_xgammat=8.591556675
     --set material.grain_wall.dashpot_e_n=0.7872008061 --set material.grain_wall.dashpot_xgammat=1.240381143)
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.theta_deg=${ANGLES:-21,22,23} "${CAL[@]}" \
    --chain --out "$RUNS/brodu2013-spc10cal" --jobs 1 --quiet
