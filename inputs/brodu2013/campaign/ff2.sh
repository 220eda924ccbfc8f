#!/bin/bash
# A second ff.sh job with other angles (session 21): the main sweep's (b) points at the
# paper's settings on both cores once the spc10-cal variants are done (mu_gg = 0.4). Two
# jobs may share $RUNS/brodu2013-ff (one point per job; points.txt adds each), never the
# same angle at once: ff and ff2 in plan.txt list disjoint ANGLES (and a point one runs, the
# other's sweep skips: each run holds its directory's run.lock).
exec bash "$(dirname "$0")/ff.sh"
