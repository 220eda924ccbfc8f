#!/bin/bash
# Optional (issue 10, protocol item 3): L = 10 D against L = 20 D at 21 deg, both at the
# calibrated spc10 level from the drop (same holdup, half the grains: half the cost per
# sqrt(D/g)). The L = 20 reference is $RUNS/brodu2013-spc10cal/theta_deg=21; compare the
# steady states with `chute compare` once both are complete.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.L=10 \
    --set channel.theta_deg=16,21 --only theta_deg=21 \
    "${CAL[@]}" \
    --out "$RUNS/brodu2013-spc10cal-L10" --jobs 1 --quiet
