# Shared by the campaign scripts (source it after `cd` to the checkout).

# wait_for POINT_DIR: wait until that point's complete.json exists (the run on the core
# this job takes); no argument: return at once
wait_for() {
    [ -n "${1:-}" ] || return 0
    while [ ! -f "$1/complete.json" ]; do sleep 60; done
}

# run_child CMD ARGS...: run CMD in the background and wait for it. SIGTERM or SIGINT to
# this script is passed on (a chute run checkpoints on SIGTERM, then stops) and the script
# exits 5; a failing CMD ends the script with CMD's status.
run_child() {
    "$@" &
    local child=$!
    trap "kill -TERM $child 2>/dev/null; wait $child; exit 5" TERM INT
    wait "$child" || exit
}
