#!/usr/bin/env bash
# The training runs behind the RL verdict (docs/results.md, "The RL verdict across training
# seeds"), each step resumable: run it again to continue where it stopped (Ctrl-C or SIGTERM
# stops it; finished runs are skipped, unfinished ones resumed from their checkpoints).
#
#   bash scripts/studies/verdict_runs.sh                 # RUNS=runs/verdict BUDGET=600000 by default
#   RUNS=/data/verdict BUDGET=1200000 bash scripts/studies/verdict_runs.sh   # a larger budget extends the runs
#   SHORT=1 RUNS=/tmp/v OUT=/tmp/r bash scripts/studies/verdict_runs.sh      # the whole pipeline, tiny (CI)
#   PARALLEL=2 bash scripts/studies/verdict_runs.sh      # two workers side by side (see below)
#   DRY_RUN=1 bash scripts/studies/verdict_runs.sh       # train nothing: what each step would do, and the steps left
#   DEADLINE=15:15 PARALLEL=2 bash scripts/studies/verdict_runs.sh   # SAC only where it finishes by then (below)
#
# 1. a small hyperparameter search per algorithm, on tuning seeds only (Changing-v0, whose
#    structure the family shares); 2. PPO with 5 training seeds on every family task where a hand
#    schedule beats or ties the best constant, SAC with 3 on one of them, the paper's task with 3
#    (the sanity check), and each of them on the deterministic loop (weight_noise=false: kT as a
#    gain only) with 3 per task; 3. the verdict over all of them with rliable, and the temperature
#    against the gain, replayed and trained (lylatherm verdict).
#
# The runs of step 2 are jobs of one seed each (SAC's searches are jobs too), taken in a fixed
# order. PARALLEL=N starts N workers, each taking the first job nobody has taken whose search is
# done, so the workers stay busy to the end, whatever is left (run folders are per seed, so two
# seeds of a row may train side by side). On 2 cores each of two runs keeps about 72% of a lone
# run's speed: two workers take about 1 / 1.44 of the time (docs/engine.md, "Threads for
# training"). The verdict waits for every job.
#
# DEADLINE (a time `date -d` reads): SAC keeps its replay buffer beside its checkpoints but out of
# git (*.replay.npz, about 100 MB a run at 600,000 steps), so a SAC run stopped here and resumed
# from the committed folders on another checkout goes on with an empty buffer. With DEADLINE set,
# a SAC search or seed that would not finish by then at SAC_SPEED env steps/s (default 140; two
# workers busy measured 146-183 on 2 cores) is left for the next start, and its worker goes on
# with the next job. A seed whose search is left waits with it.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/verdict}
OUT=${OUT:-results}
FAMILY=(LyLATherm-Changing-v0 LyLATherm-Noisy-v0 LyLATherm-Disturbed-v2)
if [ "${SHORT:-0}" = 1 ]; then
    # Every step on tiny runs of 0.5 s episodes: what tests/test_studies.py runs in CI.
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

# noise_flags NAME: the flags of a row's runs and search for their loop, as the array
# NOISE_FLAGS: none for an algorithm (the temperature), --set weight_noise=false for one with
# -gain (trained on the gain alone: the deterministic loop).
noise_flags() {
    NOISE_FLAGS=()
    if [ "${1%-gain}" != "$1" ]; then
        NOISE_FLAGS=(--set weight_noise=false)
    fi
}

# search_command NAME GRID...: the hyperparameter search on Changing-v0's tuning seeds
# (resumable, into search-NAME), as the array SEARCH_COMMAND. NAME is an algorithm, or an
# algorithm with -gain: the search for its runs trained on the gain, tuned as carefully as the
# temperature's.
search_command() {
    local name=$1
    shift
    noise_flags "$name"
    SEARCH_COMMAND=(python3 scripts/studies/hyperparameter_search.py --task LyLATherm-Changing-v0 --algo "${name%-gain}"
                    "${SEARCH[@]}" --grid "$@" "${NOISE_FLAGS[@]}" --out "$RUNS/search-$name")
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

# The workers' shared state: which jobs are taken (claimed-I, made atomically by mkdir), which
# searches are done or left for the next start (search-NAME.done, .deferred), and $DEFERRED.
STATE=$(mktemp -d)
DEFERRED=$STATE/deferred
: > "$DEFERRED"
trap 'rm -rf "$STATE"' EXIT

# in_time STEPS WHAT: whether STEPS env steps of SAC finish before DEADLINE (always, without one);
# what does not is noted in $DEFERRED, and the verdict waits for it.
in_time() {
    [ -z "${DEADLINE:-}" ] && return 0
    local left need
    left=$(($(date -d "$DEADLINE" +%s) - $(date +%s)))
    need=$(($1 / ${SAC_SPEED:-140}))
    [ "$need" -le "$left" ] && return 0
    echo "$2: about $((need / 60)) min of SAC, $((left / 60)) min before DEADLINE=$DEADLINE: left for the next start" |
        tee -a "$DEFERRED" >&2
    return 1
}

# sac_search NAME: SAC's search (NAME sac, or sac-gain: trained on the gain, with its own
# search), only if it finishes before DEADLINE; marks it done or left for the next start.
sac_search() {
    search_command "$1" "${SAC_GRID[@]}"
    if [ "$DRY" = 0 ] && ! in_time "$(steps_left "${SEARCH_COMMAND[@]}")" "$RUNS/search-$1"; then
        touch "$STATE/search-$1.deferred"
        return 0
    fi
    search "$1" "${SAC_GRID[@]}"
    touch "$STATE/search-$1.done"
}

# sac_run NAME SEED: one SAC seed on Changing-v0 with its search's flags, only if it finishes
# before DEADLINE (nothing, when its search was left for the next start).
sac_run() {
    local name=$1 seed=$2 hyper
    [ -e "$STATE/search-$name.deferred" ] && return 0
    hyper=$(flags "$name" "${SAC_GRID[@]}")
    noise_flags "$name"
    local run=(lylatherm train --task LyLATherm-Changing-v0 --algo sac $hyper "${NOISE_FLAGS[@]}" --seeds "$seed"
               --timesteps "$BUDGET" "${KEEP[@]}" "${TRAIN[@]}" --out "$RUNS/$name-LyLATherm-Changing-v0")
    if [ "$DRY" = 1 ] || in_time "$(steps_left "${run[@]}")" "$RUNS/$name-LyLATherm-Changing-v0/seed-$seed"; then
        "${run[@]}"
    fi
}

# PPO's grid reaches 3e-3: in an earlier search the best of 1e-4, 3e-4 and 1e-3 was the largest.
search ppo "${PPO_GRID[@]}"
PPO=$(flags ppo "${PPO_GRID[@]}")
search ppo-gain "${PPO_GRID[@]}"
PPO_GAIN=$(flags ppo-gain "${PPO_GRID[@]}")

# ppo_run NAME TASK SEED: one PPO seed, NAME ppo (on the temperature) or ppo-gain (on the gain
# alone, weight_noise=false: no Wiener increments to draw, so these run faster), with its own
# search's flags.
ppo_run() {
    local name=$1 task=$2 seed=$3 hyper=$PPO
    if [ "$name" = ppo-gain ]; then
        hyper=$PPO_GAIN
    fi
    noise_flags "$name"
    lylatherm train --task "$task" --algo ppo $hyper "${NOISE_FLAGS[@]}" --seeds "$seed" --timesteps "$BUDGET" "${KEEP[@]}" \
        "${TRAIN[@]}" --out "$RUNS/$name-$task"
}

# The jobs in the order they are taken: PPO on the family's tasks, the paper's task, PPO on the
# gain on Changing-v0 and Noisy-v0, SAC on the temperature (its search, then its seeds), SAC on
# the gain (its search, then its seeds), PPO on the gain on Disturbed-v2 and the paper's task.
# SAC's seeds go before the PPO left: a SAC run should finish on the machine that holds its
# replay buffer (DEADLINE), while a PPO run resumes anywhere from its committed checkpoints.
JOBS=()
for task in "${FAMILY[@]}"; do
    for seed in "${FIVE[@]}"; do JOBS+=("ppo_run ppo $task $seed"); done
done
for seed in "${THREE[@]}"; do JOBS+=("ppo_run ppo LyLATherm-v0 $seed"); done
for task in LyLATherm-Changing-v0 LyLATherm-Noisy-v0; do
    for seed in "${THREE[@]}"; do JOBS+=("ppo_run ppo-gain $task $seed"); done
done
JOBS+=("sac_search sac")
for seed in "${THREE[@]}"; do JOBS+=("sac_run sac $seed"); done
JOBS+=("sac_search sac-gain")
for seed in "${THREE[@]}"; do JOBS+=("sac_run sac-gain $seed"); done
for task in LyLATherm-Disturbed-v2 LyLATherm-v0; do
    for seed in "${THREE[@]}"; do JOBS+=("ppo_run ppo-gain $task $seed"); done
done

# ready JOB...: whether a job can start now: a SAC seed once its search is done or left.
ready() {
    [ "$1" != sac_run ] || [ -e "$STATE/search-$2.done" ] || [ -e "$STATE/search-$2.deferred" ]
}

# worker ID: takes the first job not yet taken that is ready, runs it, and starts over; waits
# while the jobs left wait for a search another worker runs; returns when every job is taken.
worker() {
    local i waiting
    while :; do
        waiting=0
        for i in "${!JOBS[@]}"; do
            [ -d "$STATE/claimed-$i" ] && continue
            # shellcheck disable=SC2086  # a job is a function and its words
            if ! ready ${JOBS[$i]}; then
                waiting=1
                continue
            fi
            mkdir "$STATE/claimed-$i" 2>/dev/null || continue
            [ "${PARALLEL:-1}" -gt 1 ] && echo "[worker $1] ${JOBS[$i]}" >&2
            ${JOBS[$i]}
            continue 2
        done
        [ "$waiting" = 0 ] && return 0
        sleep 5
    done
}

if [ "${PARALLEL:-1}" -gt 1 ] && [ "$DRY" = 0 ]; then
    WORKERS=()
    for id in $(seq "$PARALLEL"); do
        worker "$id" &
        WORKERS+=($!)
    done
    # A failure of one worker stops the others (their runs, then them); every run resumes on the
    # next start. Ctrl-C stops them all at once; to stop a background pipeline started with
    # setsid, SIGTERM its process group, which holds its runs and nothing else:
    # kill -TERM -- -"$(pgrep -o -f scripts/studies/verdict_runs.sh)" (a pattern given to pkill may
    # match another pipeline's processes, a test's among them).
    stop_workers() {
        for pid in "${WORKERS[@]}"; do
            pkill -TERM -P "$pid" 2>/dev/null || true
            kill -TERM "$pid" 2>/dev/null || true
        done
    }
    trap 'stop_workers; rm -rf "$STATE"' EXIT
    for _ in "${WORKERS[@]}"; do
        wait -n
    done
    trap 'rm -rf "$STATE"' EXIT
else
    worker 1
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
