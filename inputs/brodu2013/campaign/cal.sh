# Sourced by the campaign scripts: CAL, the --set overrides of the calibrated spc10 level
# (inputs/fidelity/spc10-cal.toml: 10 steps per contact, dashpots from
# `chute contact --calibrate`), so that every script runs the same numerics.
CAL=(--set numerics.dt=none --set numerics.steps_per_contact=10
     --set material.grain_grain.dashpot_e_n=0.9585480946 --set material.grain_grain.dashpot_xgammat=8.591556675
     --set material.grain_wall.dashpot_e_n=0.7872008061 --set material.grain_wall.dashpot_xgammat=1.240381143)
