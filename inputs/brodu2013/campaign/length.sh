#!/bin/bash
# Optional (issue 10, protocol item 3): L = 10 D against L = 20 D at 21 deg, both at the
# calibrated spc10 level from the drop (same holdup, half the grains: half the cost per
# sqrt(D/g)). The L = 20 reference is $RUNS/brodu2013-spc10cal/theta_deg=21; compare the
# steady states with `chute compare` once both are complete.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.L=10 \
    --set channel.theta_deg=16,21 --only theta_deg=21 \
    --set numerics.dt=none --set numerics.steps_per_contact=10 \
    --set material.grain_grain.dashpot_e_n=0.9585480946 --set material.grain_grain.dashpot_xgammat=8.591556675 \
    --set material.grain_wall.dashpot_e_n=0.7872008061 --set material.grain_wall.dashpot_xgammat=1.240381143 \
    --out "$RUNS/brodu2013-spc10cal-L10" --jobs 1 --quiet
