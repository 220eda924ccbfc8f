#!/bin/bash
# A third ff.sh job (session 23): (b) 19 on the core that ran (b) 15, so the main sweep's
# last paper-settings points (17 and 19) run at once on both cores; seed 7 at 16 waits for
# it. plan.txt gives it SRC=$RUNS/brodu2013-spc10cal-drop: the drop's spc10-cal 19. Same
# output directory as ff and ff2, disjoint ANGLES (see ff2.sh).
exec bash "$(dirname "$0")/ff.sh"
