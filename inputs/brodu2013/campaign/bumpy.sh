#!/bin/bash
# Variant 2 of issue 10: a bumpy base (fixed grains glued on the plane, otherwise the
# reference scene with its flat frictional side walls), the paper's settings, each angle
# from the drop to its outcome. Paper (Sec. IV B): flows only above 22 deg, with a kinetic
# energy of ~1 m g D per grain (~100 on the flat base). ANGLES=21,23 by default (one
# below, one above the paper's threshold), one core. A dense slow pile costs ~3x a flow
# per step (25 CPU-s per sqrt(D/g) at 13 deg on the flat base): plan ~1 CPU-h per
# arrest, more for a flow.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml --set channel.base=bumpy \
    --set channel.theta_deg=${ANGLES:-21,23} --out "${OUT:-$RUNS/brodu2013-bumpy}" --jobs 1 --quiet
