#!/bin/bash
# Angle continuation (issue 10, protocol item 2), measured at the calibrated spc10 level:
# 22 deg started from the 21 deg steady state (`--chain`: 21 is complete and skipped,
# 22 starts from its final state) against 22 deg from the drop; both until steady + 500.
# Needs $RUNS/brodu2013-spc10cal/theta_deg=21 complete. Compare the times to steady and
# the steady states with `chute compare`.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
[ -f "$RUNS/brodu2013-spc10cal/theta_deg=21/complete.json" ] || {
    echo "continuation.sh: $RUNS/brodu2013-spc10cal/theta_deg=21 is not complete yet" >&2; exit 2; }
nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.theta_deg=21,22 "${CAL[@]}" \
    --chain --out "$RUNS/brodu2013-spc10cal" --quiet &
a=$!
nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.theta_deg=22,23 "${CAL[@]}" \
    --only theta_deg=22 --out "$RUNS/brodu2013-spc10cal-drop" --jobs 1 --quiet &
b=$!
trap 'kill -TERM $a $b 2>/dev/null; wait; exit 5' TERM INT
wait
