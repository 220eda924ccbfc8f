#!/bin/bash
# The paper's settings started from the fast branch's spc10-cal steady states
# ($RUNS/brodu2013-spc10cal-down, reached downwards from the convective 20; ff.sh with SRC
# and OUT): is the second steady state at 17-19 deg a state of the paper's numerics, or
# of spc10-cal's? At 18 deg the fast state (KE 30.2, mu_w 0.353, Table II 0.35) stands
# beside the slow one (KE 7.0, mu_w 0.300); the paper's settings from it either stay fast
# or fall to the slow state. ANGLES=18 by default; WAIT as in ff.sh.
RUNS=${RUNS:-/root/chute-runs}
export ANGLES=${ANGLES:-18}
export SRC=${SRC:-$RUNS/brodu2013-spc10cal-down}
export OUT=${OUT:-$RUNS/brodu2013-ff-down}
exec bash "$(dirname "$0")/ff.sh"
