#!/bin/bash
# Commit the compact states of a campaign's running points every PERIOD seconds, so that a
# session cut off by its machine loses at most PERIOD of a run (results/launch-wip/README.md).
#
#     inputs/brodu2013/campaign/snapshot.sh RUNS PERIOD GROUP [GROUP ...] &
#     e.g. inputs/brodu2013/campaign/snapshot.sh /work/runs 1800 launch/map launch/map-long library-example &
#
# Run from the checkout (it commits there, only results/launch-wip, with `git commit --
# PATH`: whatever else is staged stays staged). Each GROUP (a sweep directory under RUNS)
# is exported with `chute sweep --collect` (which exits 1 while points are unfinished);
# of each point it keeps scene.toml, run_info.json, state.npz, state.json,
# sampler_state.npz and the provenance, enough for `chute restore`; a complete point
# (complete.json) and a point of launch/map already committed complete in
# results/launch/map are left out (commit those as results); a snapshot
# never replaces a later state by an earlier one (a rerun from the drop starts at t = 0).
set -u
RUNS=$1; PERIOD=$2; shift 2
CHECKOUT=$(git rev-parse --show-toplevel); cd "$CHECKOUT"
TMP=$(mktemp -d)
later() {  # 1 if the state in $1 is later than the one in $2 (or $2 has none)
    python3 - "$1" "$2" <<'PY'
import json, os, sys
def t(d):
    for f in ("state.json", "run_info.json"):
        p = os.path.join(d, f)
        if os.path.isfile(p):
            return float(json.load(open(p)).get("time", 0))
    return -1.0
print(int(t(sys.argv[1]) > t(sys.argv[2])))
PY
}
while true; do
    sleep "$PERIOD"
    for group in "$@"; do
        src=$RUNS/$group; [ -d "$src" ] || continue
        out=$TMP/$group; rm -rf "$out"
        .venv/bin/python -m study.cli sweep --collect "$src" --export "$out" > "$TMP/export.log" 2>&1
        [ -d "$out" ] || continue
        for d in "$out"/*/; do
            d=${d%/}; [ -f "$d/state.npz" ] || continue
            point=$(basename "$d")
            [ -f "$d/complete.json" ] && continue  # complete: a result to commit, not a wip
            if [ "$group" = launch/map ]; then
                [ -d "results/launch/map/$point" ] && continue
                name=$point
            else
                name="$(basename "$group")-$point"
            fi
            dst=results/launch-wip/$name
            [ "$(later "$d" "$dst")" = 1 ] || continue
            mkdir -p "$dst"
            for f in scene.toml run_info.json state.npz state.json sampler_state.npz \
                     started_from.txt start_source.json; do
                [ -f "$d/$f" ] && cp "$d/$f" "$dst/$f"
            done
        done
    done
    for _ in 1 2 3; do  # another commit may hold the index lock
        git add results/launch-wip && git commit -q -m "launch-wip: compact states of the running points at $(date -u +%H:%M) (automatic snapshot every $PERIOD s; not results yet)" -- results/launch-wip && break
        sleep 20
    done
done
