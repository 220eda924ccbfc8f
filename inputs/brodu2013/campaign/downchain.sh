#!/bin/bash
# spc10-cal 19 deg from the steady 20 deg state downwards (chain.sh with CHAIN_FROM and OUT),
# beside the 19 reached upwards from 18 (steady, unidirectional, no rolls): does the
# convective state persist below the angle where rolls appear from below (hysteresis at
# the regime change; the paper suspects it for starts above the final energy, and finds
# rolls from 19 deg where ours appear from 20)? Waits for 20's complete.json.
RUNS=${RUNS:-/root/chute-runs}
export ANGLES=${ANGLES:-19}
export CHAIN_FROM=${CHAIN_FROM:-$RUNS/brodu2013-spc10cal/theta_deg=20}
export OUT=${OUT:-$RUNS/brodu2013-spc10cal-down}
export WAIT=${WAIT:-$CHAIN_FROM}
exec bash "$(dirname "$0")/chain.sh"
