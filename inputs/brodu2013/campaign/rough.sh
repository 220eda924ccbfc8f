#!/bin/bash
# Variant 2 of issue 10 on a random bumpy base: bumpy.sh with BASE=rough (fixed grains at
# random on the plane, channel.base = "rough"), its own job name so that it can follow
# the lattice base's runs in plan.txt. Settings as bumpy.sh (LEVEL, ANGLES, OUT, WAIT).
export BASE=rough
exec bash "$(dirname "$0")/bumpy.sh"
