#!/bin/bash
# Hysteresis at the regime change (issue 10, protocol item 2; the paper's robust
# direction): spc10-cal 20 deg from the steady 19 deg state, upwards (chain.sh with
# --chain-from), beside spc10-cal 20 reached downwards from 21 (convective, KE 48.8) in
# brodu2013-spc10cal. ANGLES=20 by default; it waits for the 19 point's complete.json.
RUNS=${RUNS:-/root/chute-runs}
export ANGLES=${ANGLES:-20}
export CHAIN_FROM=${CHAIN_FROM:-$RUNS/brodu2013-spc10cal/theta_deg=19}
export OUT=${OUT:-$RUNS/brodu2013-spc10cal-up}
export WAIT=${WAIT:-$CHAIN_FROM}
exec bash "$(dirname "$0")/chain.sh"
