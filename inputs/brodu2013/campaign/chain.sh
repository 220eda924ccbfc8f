#!/bin/bash
# The main sweep at the calibrated spc10 level by angle continuation
# (issue 10, protocol item 2, measured at 22 deg: the same steady state as from the drop in
# 229 instead of 520 sqrt(D/g)): each angle starts from the steady state of the one below
# (`--chain`; complete points are skipped). Needs $RUNS/brodu2013-spc10cal/theta_deg=22
# complete (continuation.sh). ANGLES=21,20,19 runs downward from 21 (from above: check
# against the drop, the paper suspects hysteresis there); ANGLES=17,18,19 upward from the
# complete 17 (the paper's robust direction, from a lower energy). WAIT as in spc10cal.sh.
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
# WAIT=POINT_DIR first waits for that point's complete.json (the run on the core it takes)
wait_for "${WAIT:-}"
# CHAIN_FROM=POINT_DIR starts the first angle from that run's newest state (--chain-from),
# OUT=DIR writes the chain there (upchain.sh: 20 from 19 beside the 20 reached from 21)
FROM=(); [ -n "${CHAIN_FROM:-}" ] && FROM=(--chain-from "$CHAIN_FROM")
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.theta_deg=${ANGLES:-21,22,23} "${CAL[@]}" \
    --chain "${FROM[@]}" --out "${OUT:-$RUNS/brodu2013-spc10cal}" --jobs 1 --quiet
