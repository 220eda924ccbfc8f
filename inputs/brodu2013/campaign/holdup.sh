#!/bin/bash
# Variant 3 of issue 10: mass holdup 1 and 3 at 21 deg (paper Sec. IV C: holdup 1 goes
# dilute without secondary flows; rolls appear between holdup 3 and 4), at the spc10-cal
# level (its steady state at 21 deg is within 5 % of the paper's settings, rules.toml
# [classes.convective.steady]), each from the drop to steady and a 500 average. One core.
# HOLDUPS=1,3 by default.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
wait_for "${WAIT:-}"
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.theta_deg=21 \
    --set channel.mass_holdup=${HOLDUPS:-1,3} "${CAL[@]}" \
    --out "${OUT:-$RUNS/brodu2013-holdup}" --jobs 1 --quiet
