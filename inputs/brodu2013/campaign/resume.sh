#!/bin/bash
# Start of a session: start every job of plan.txt (start.sh NAME with its settings) that
# is not already running; each resumes from its newest checkpoint (start.sh restores a
# lost $RUNS from the committed exports first).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
export RUNS=${RUNS:-/root/chute-runs}
grep -v '^\s*#' "$here/plan.txt" | while read -r name settings; do
    [ -n "$name" ] || continue
    if [ -f "$RUNS/$name.pid" ] && kill -0 "$(cat "$RUNS/$name.pid")" 2>/dev/null; then
        echo "resume.sh: $name already running (pid $(cat "$RUNS/$name.pid"))"; continue
    fi
    echo "resume.sh: $name ${settings}"
    # settings are shell assignments (quotes allowed), from the committed plan.txt
    ( eval "export $settings"; bash "$here/start.sh" "$name" | tail -n 1 )
done
