#!/bin/bash
# End of a session, before export.sh: SIGTERM every running campaign job ($RUNS/*.pid);
# each run writes a checkpoint and exits. Waits until they all have (at most ~3 min).
RUNS=${RUNS:-/root/chute-runs}
pids=()
for f in "$RUNS"/*.pid; do
    [ -f "$f" ] || continue
    pid=$(cat "$f")
    if kill -0 "$pid" 2>/dev/null; then
        echo "stop.sh: $(basename "$f" .pid) (pid $pid)"; kill -TERM "$pid"; pids+=("$pid")
    fi
done
for _ in $(seq 180); do
    alive=0
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [ $alive = 0 ] && break
    sleep 1
done
pgrep -f "chute run" > /dev/null && echo "stop.sh: chute runs still alive: $(pgrep -f 'chute run' | tr '\n' ' ')" || echo "stop.sh: every job stopped"
