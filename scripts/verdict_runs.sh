#!/usr/bin/env bash
# The training runs behind the RL verdict (docs/results.md, "The RL verdict across training
# seeds"), in order, each step resumable: run it again to continue where it stopped (Ctrl-C or
# SIGTERM stops it; finished runs are skipped, unfinished ones resumed from their checkpoints).
#
#   bash scripts/verdict_runs.sh                 # RUNS=runs/verdict BUDGET=600000 by default
#   RUNS=/data/verdict BUDGET=1200000 bash scripts/verdict_runs.sh   # a larger budget extends the runs
#   SHORT=1 RUNS=/tmp/v OUT=/tmp/r bash scripts/verdict_runs.sh      # the whole pipeline, tiny (CI)
#   PARALLEL=2 bash scripts/verdict_runs.sh      # two lanes of runs side by side (see below)
#   DRY_RUN=1 bash scripts/verdict_runs.sh       # train nothing: what each step would do, and the steps left
#   DEADLINE=15:15 PARALLEL=2 bash scripts/verdict_runs.sh   # SAC only where it finishes by then (below)
#
# DEADLINE (a time `date -d` reads): SAC keeps its replay buffer beside its checkpoints but out of
# git (*.replay.npz, about 100 MB a run at 600,000 steps), so a SAC run stopped here and resumed
# from the committed folders on another checkout goes on with an empty buffer. With DEADLINE set,
# a SAC search or seed that would not finish by then at SAC_SPEED env steps/s (default 105, as
# measured with both lanes busy) is left for the next start, and its lane goes on with its PPO runs.
#
# PARALLEL=2 trains two lanes side by side (PPO on the family's tasks and SAC on the gain in
# one; the paper's task, PPO on the gain and SAC on the temperature in the other, about as long
# at the speeds measured: PPO 170-230 env steps/s a lane, PPO on the gain 450-540, SAC 100-120):
# on 2 cores each run keeps about 72% of a lone run's speed, so the whole takes about 1 / 1.44
# of the time (docs/engine.md, "Threads for training"). The lanes write different run folders;
# the verdict waits for both.
#
# 1. a small hyperparameter search per algorithm, on tuning seeds only (Changing-v0, whose
#    structure the family shares); 2. PPO with 5 training seeds on every family task where a hand
#    schedule beats or ties the best constant, SAC with 3 on one of them, the paper's task with 3
#    (the sanity check), and each of them on the deterministic loop (weight_noise=false: kT as a
#    gain only) with 3 per task; 3. the verdict over all of them with rliable, and the temperature against the gain,
#    replayed and trained (lylatherm verdict).
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-runs/verdict}
OUT=${OUT:-results}
FAMILY=(LyLATherm-Changing-v0 LyLATherm-Noisy-v0 LyLATherm-Disturbed-v2)
if [ "${SHORT:-0}" = 1 ]; then
    # Every step on tiny runs of 0.5 s episodes: what tests/test_examples.py runs in CI.
    BUDGET=${BUDGET:-128}
    FIVE=(0 1) THREE=(0 1)
    SEARCH=(--short) PPO_GRID=(learning_rate=1e-4,1e-3) SAC_GRID=(learning_rate=1e-3)
    TRAIN=(--t-f 0.5 --control-interval 0.05 --num-envs 2 --checkpoint-every 64 --no-progress)
    VERDICT=(--seeds 2 --tuning-seeds 1 --sweep-points 2 --reps 50 --no-progress)
else
    BUDGET=${BUDGET:-600000}
    FIVE=(0 1 2 3 4) THREE=(0 1 2)
    SEARCH=() PPO_GRID=(learning_rate=1e-4,3e-4,1e-3,3e-3 n_steps=128,256) SAC_GRID=(learning_rate=1e-4,3e-4,1e-3,3e-3)
    # SAC's grid reaches 3e-3 too: the best of its first search (1e-4, 3e-4, 1e-3) was the largest.
    TRAIN=() VERDICT=()
fi

# Only the two newest checkpoints of a run are kept: the run folders stay small enough to be
# committed (runs/verdict is in the repository), so a later session or machine resumes them.
KEEP=(--keep-checkpoints 2)

# A dry run trains nothing: every lylatherm train says what it would do (lylatherm train --dry-run).
DRY=0
if [ "${DRY_RUN:-0}" = 1 ]; then
    DRY=1 TRAIN+=(--dry-run)
fi

# search_command NAME GRID...: the hyperparameter search on Changing-v0's tuning seeds
# (resumable, into search-NAME), as the array SEARCH_COMMAND. NAME is an algorithm, or an
# algorithm with -gain: the search for its runs trained on the gain (weight_noise=false), tuned
# as carefully as the temperature's.
search_command() {
    local name=$1 set=()
    shift
    if [ "${name%-gain}" != "$name" ]; then
        set=(--set weight_noise=false)
    fi
    SEARCH_COMMAND=(python3 scripts/hyperparameter_search.py --task LyLATherm-Changing-v0 --algo "${name%-gain}"
                    "${SEARCH[@]}" --grid "$@" "${set[@]}" --out "$RUNS/search-$name")
}

# steps_left COMMAND...: the env steps the command's dry run says are left (lylatherm train
# --seeds ends its dry run with "N of M env steps left", the search with "N env steps left").
steps_left() {
    "$@" --dry-run 2>&1 | sed -n 's/.*: \([0-9,]*\) \(of [0-9,]* \)\{0,1\}env steps left.*/\1/p' | tail -n 1 | tr -d ,
}

# search NAME GRID...: run the search (a dry run: say what each combination would do).
search() {
    search_command "$@"
    if [ "$DRY" = 1 ]; then
        "${SEARCH_COMMAND[@]}" --dry-run
        return
    fi
    "${SEARCH_COMMAND[@]}"
}

# flags NAME GRID...: the search's best combination as lylatherm train flags (the search writes
# them; none in a dry run before the search is done).
flags() {
    search_command "$@"
    if [ "$DRY" = 1 ] && [ "$(steps_left "${SEARCH_COMMAND[@]}")" != 0 ]; then
        echo "(search-$1 is not done: the runs that take its flags are checked with none)" >&2
        return
    fi
    python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["train_flags"])' "$RUNS/search-$1/search.json"
}

# in_time STEPS WHAT: whether STEPS env steps of SAC finish before DEADLINE (always, without one);
# what does not is noted in $DEFERRED, and the verdict waits for it.
DEFERRED=$(mktemp)
trap 'rm -f "$DEFERRED"' EXIT
in_time() {
    [ -z "${DEADLINE:-}" ] && return 0
    local left need
    left=$(($(date -d "$DEADLINE" +%s) - $(date +%s)))
    need=$(($1 / ${SAC_SPEED:-105}))
    [ "$need" -le "$left" ] && return 0
    echo "$2: about $((need / 60)) min of SAC, $((left / 60)) min before DEADLINE=$DEADLINE: left for the next start" |
        tee -a "$DEFERRED" >&2
    return 1
}

# sac_runs NAME: SAC's search (NAME sac, or sac-gain: trained on the gain, with its own search)
# and its 3 seeds on Changing-v0, one seed at a time, each only if it finishes before DEADLINE.
sac_runs() {
    local name=$1 set=() hyper seed
    if [ "${name%-gain}" != "$name" ]; then
        set=(--set weight_noise=false)
    fi
    search_command "$name" "${SAC_GRID[@]}"
    if [ "$DRY" = 0 ] && ! in_time "$(steps_left "${SEARCH_COMMAND[@]}")" "$RUNS/search-$name"; then
        return 0
    fi
    search "$name" "${SAC_GRID[@]}"
    hyper=$(flags "$name" "${SAC_GRID[@]}")
    for seed in "${THREE[@]}"; do
        local run=(lylatherm train --task LyLATherm-Changing-v0 --algo sac $hyper "${set[@]}" --seeds "$seed"
                   --timesteps "$BUDGET" "${KEEP[@]}" "${TRAIN[@]}" --out "$RUNS/$name-LyLATherm-Changing-v0")
        if [ "$DRY" = 1 ] || in_time "$(steps_left "${run[@]}")" "$RUNS/$name-LyLATherm-Changing-v0/seed-$seed"; then
            "${run[@]}"
        fi
    done
}

# PPO's grid reaches 3e-3: in an earlier search the best of 1e-4, 3e-4 and 1e-3 was the largest.
search ppo "${PPO_GRID[@]}"
PPO=$(flags ppo "${PPO_GRID[@]}")
search ppo-gain "${PPO_GRID[@]}"
PPO_GAIN=$(flags ppo-gain "${PPO_GRID[@]}")

# gain_runs TASK: PPO trained on the gain alone (weight_noise=false: no Wiener increments to
# draw, so these run faster), with 3 seeds and the gain's own search's flags.
gain_runs() {
    lylatherm train --task "$1" --algo ppo $PPO_GAIN --set weight_noise=false --seeds "${THREE[@]}" \
        --timesteps "$BUDGET" "${KEEP[@]}" "${TRAIN[@]}" --out "$RUNS/ppo-gain-$1"
}

# Lane 1: PPO with 5 seeds on every family task, then SAC's search and runs on the gain (on
# Changing-v0, with its own search).
family_runs() {
    for task in "${FAMILY[@]}"; do
        lylatherm train --task "$task" --algo ppo $PPO --seeds "${FIVE[@]}" --timesteps "$BUDGET" "${KEEP[@]}" \
            "${TRAIN[@]}" --out "$RUNS/ppo-$task"
    done
    sac_runs sac-gain
}

# Lane 2: the paper's task, PPO on the gain on Changing-v0 and Noisy-v0, SAC's search and runs on
# the temperature, then PPO on the gain on Disturbed-v2 and the paper's task.
other_runs() {
    lylatherm train --task LyLATherm-v0 --algo ppo $PPO --seeds "${THREE[@]}" --timesteps "$BUDGET" "${KEEP[@]}" \
        "${TRAIN[@]}" --out "$RUNS/ppo-LyLATherm-v0"
    gain_runs LyLATherm-Changing-v0
    gain_runs LyLATherm-Noisy-v0
    sac_runs sac
    gain_runs LyLATherm-Disturbed-v2
    gain_runs LyLATherm-v0
}

if [ "${PARALLEL:-1}" = 2 ] && [ "$DRY" = 0 ]; then
    family_runs &
    lane=$!
    # A failure or a stop of lane 2 stops lane 1 too (its run, then the lane); both resume on
    # the next start. Ctrl-C stops both lanes at once; to stop a background pipeline started
    # with setsid, SIGTERM its process group, which holds its runs and nothing else:
    # kill -TERM -- -"$(pgrep -o -f scripts/verdict_runs.sh)" (a pattern given to pkill may
    # match another pipeline's processes, a test's among them).
    trap 'pkill -TERM -P "$lane" 2>/dev/null; kill -TERM "$lane" 2>/dev/null; rm -f "$DEFERRED"' EXIT
    other_runs
    wait "$lane"
    trap 'rm -f "$DEFERRED"' EXIT
else
    family_runs
    other_runs
fi

if [ "$DRY" = 1 ]; then
    echo "then: lylatherm verdict over every run, into $OUT/verdict" >&2
    exit 0
fi
# SAC left for the next start (DEADLINE): the verdict waits for it.
if [ -s "$DEFERRED" ]; then
    echo "SAC runs are left for the next start (DEADLINE=$DEADLINE): no verdict yet" >&2
    exit 0
fi
# One verdict over every run: the gain's runs (ppo-gain-*) sit beside the temperature's of their
# task, on the same baselines, with the temperature-against-gain table between them.
lylatherm verdict "$RUNS"/ppo-*/seed-* "$RUNS"/sac-*/seed-* "${VERDICT[@]}" --out "$OUT/verdict"
