#!/bin/bash
# Variant 2 of issue 10: a bumpy base (fixed grains glued on the plane, otherwise the
# reference scene with its flat frictional side walls), the paper's settings, each angle
# from the drop to its outcome. Paper (Sec. IV B): flows only above 22 deg, with a kinetic
# energy of ~1 m g D per grain (~100 on the flat base). ANGLES=21,23 by default (one
# below, one above the paper's threshold), one core. A dense slow pile costs ~3x a flow
# per step (25 CPU-s per sqrt(D/g) at 13 deg on the flat base): plan ~1 CPU-h per
# arrest, more for a flow.
# LEVEL=spc10-cal runs the calibrated cheap level instead (cal.sh; ~6x cheaper, verified
# within 5 % at 21-22 deg on the flat base), into $RUNS/brodu2013-spc10cal-bumpy.
# BASE=rough puts the fixed grains at random (channel.base = "rough", 75 % of the base's
# area: the glued grains of experiments) instead of on a triangular lattice ("bumpy"),
# into $RUNS/brodu2013[-spc10cal]-rough (rough.sh).
# WAIT=POINT_DIR first waits for that point's complete.json (the run on the core it takes).
cd "$(dirname "$0")/../../.."
source inputs/brodu2013/campaign/lib.sh  # wait_for, run_child
RUNS=${RUNS:-/root/chute-runs}
source inputs/brodu2013/campaign/cal.sh  # CAL: the spc10-cal overrides
wait_for "${WAIT:-}"
BASE=${BASE:-bumpy}
NUM=(); DEF=$RUNS/brodu2013-$BASE
if [ "${LEVEL:-paper}" = spc10-cal ]; then NUM=("${CAL[@]}"); DEF=$RUNS/brodu2013-spc10cal-$BASE; fi
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.base=$BASE \
    --set channel.theta_deg=${ANGLES:-21,23} "${NUM[@]}" --out "${OUT:-$DEF}" --jobs 1 --quiet
