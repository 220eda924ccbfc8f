#!/bin/bash
# A second mugg.sh job with other angles (session 22): mu_gg = 0.4 at 19 from the drop,
# after the queue of the core it takes. At 20 mu_gg = 0.4 has rolls (session 22: KE 37.5,
# |psi| peak 0.029) where the paper's end of the unidirectional range moved up 1 deg; 19
# brackets that end from below (mu_gg = 0.33 from the drop: 19 unidirectional, 20 rolls).
# Same output directory as mugg.sh, disjoint angles (each run holds its run.lock).
exec bash "$(dirname "$0")/mugg.sh"
