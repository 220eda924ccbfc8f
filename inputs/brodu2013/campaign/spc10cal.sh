#!/bin/bash
# (b) stage 1 (issue 10): the calibrated 10-steps-per-contact level from the drop
# (inputs/fidelity/spc10-cal.toml's dashpots, from `chute contact --calibrate`).
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml \
    --set channel.theta_deg=16,21 --set numerics.dt=none --set numerics.steps_per_contact=10 \
    --set material.grain_grain.dashpot_e_n=0.9585480946 --set material.grain_grain.dashpot_xgammat=8.591556675 \
    --set material.grain_wall.dashpot_e_n=0.7872008061 --set material.grain_wall.dashpot_xgammat=1.240381143 \
    --out "$RUNS/brodu2013-spc10cal" --jobs 2 --quiet
