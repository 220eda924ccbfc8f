#!/bin/bash
# The fidelity of spc10-cal on a bumpy base (variant 2 runs at spc10-cal, which no ladder
# measures there): the paper's settings started from the random base's spc10-cal steady
# states ($RUNS/brodu2013-spc10cal-rough; ff.sh with BASE, SRC and OUT) until steady again,
# then the 500 average; `chute compare` of the two gives what spc10-cal does to a flow on
# glued grains. ANGLES=21 by default (steady at spc10-cal: KE 1.23, mu_w 0.203); WAIT as
# in ff.sh.
RUNS=${RUNS:-/root/chute-runs}
export BASE=rough
export ANGLES=${ANGLES:-21}
export SRC=${SRC:-$RUNS/brodu2013-spc10cal-rough}
export OUT=${OUT:-$RUNS/brodu2013-ff-rough}
exec bash "$(dirname "$0")/ff.sh"
