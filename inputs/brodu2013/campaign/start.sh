#!/bin/bash
# bash inputs/brodu2013/campaign/start.sh NAME: run NAME.sh in the background, its output
# appended to $RUNS/brodu2013-NAME.out, its pid in $RUNS/NAME.pid.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
RUNS=${RUNS:-/root/chute-runs}
name=${1:?usage: start.sh sweep|spc10cal|next}
[ -f "$here/$name.sh" ] || { echo "start.sh: no $here/$name.sh" >&2; exit 2; }
mkdir -p "$RUNS"
# a lost run directory comes back from its committed export first (restore.sh)
[ "$name" = restore ] || RUNS=$RUNS bash "$here/restore.sh" | grep -v ": kept:" || true
if [ -f "$RUNS/$name.pid" ] && kill -0 "$(cat "$RUNS/$name.pid")" 2>/dev/null; then
    echo "start.sh: $name is already running (pid $(cat "$RUNS/$name.pid"))" >&2; exit 1
fi
# setsid: each job is its own process group, so stopping one (kill -TERM -- -PID) spares the others
RUNS=$RUNS setsid nohup bash "$here/$name.sh" >> "$RUNS/$name.out" 2>&1 &
echo $! > "$RUNS/$name.pid"
echo "start.sh: $name started (pid $!), output in $RUNS/$name.out"
