#!/bin/bash
# (a) The main sweep (issue 10): the paper's settings, one rank per point, 2 at a time.
cd "$(dirname "$0")/../../.."
RUNS=${RUNS:-/root/chute-runs}
exec nice -n 5 .venv/bin/chute sweep inputs/brodu2013/reference.toml \
    --set channel.theta_deg=16,21,13,14,18,23,20,15,17,19,22 \
    --out "$RUNS/brodu2013" --jobs 2 --quiet
