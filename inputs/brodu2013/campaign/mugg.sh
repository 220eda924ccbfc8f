#!/bin/bash
# Variant 4 of issue 10: grain/grain friction mu_gg = 0.4 instead of Table I's 0.33, the
# reference scene otherwise, at the calibrated cheap level (cal.sh), each angle from the
# drop to its outcome. Paper (Sec. IV C): "shifted the start and end of the unidirectional
# flows up by 1 deg". Our spc10-cal flows from the drop start between 14 (arrested) and 15
# (flowing), rolls from 20 (from 19 and from 21): ANGLES=15,20 by default, each one degree
# above a threshold, tells whether both move up (15 arrests, 20 has no rolls). MU sets
# another mu_gg. WAIT=POINT_DIR first waits for that point's complete.json.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
MU=${MU:-0.4}
wait_for "${WAIT:-}"
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml "${CAL[@]}" \
    --set material.grain_grain.mu=$MU --set channel.theta_deg=${ANGLES:-15,20} \
    --out "${OUT:-$RUNS/brodu2013-spc10cal-mugg$MU}" --jobs 1 --quiet
