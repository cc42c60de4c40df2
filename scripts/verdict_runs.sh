#!/usr/bin/env bash
# The training runs behind the RL verdict (docs/results.md, "The RL verdict across training
# seeds"), in order, each step resumable: run it again to continue where it stopped (Ctrl-C or
# SIGTERM stops it; finished runs are skipped, unfinished ones resumed from their checkpoints).
#
#   bash scripts/verdict_runs.sh                 # RUNS=runs/verdict BUDGET=600000 by default
#   RUNS=/data/verdict BUDGET=1200000 bash scripts/verdict_runs.sh   # a larger budget extends the runs
#
# 1. a small hyperparameter search per algorithm, on tuning seeds only (Changing-v0, whose
#    structure the family shares); 2. PPO with 5 training seeds on every family task where a hand
#    schedule beats or ties the best constant, SAC with 3 on one of them, the paper's task with 3
#    (the sanity check), and PPO on the deterministic loop (weight_noise=false: kT as a gain only)
#    with 3 per task; 3. the verdict over all of them with rliable, and the temperature-against-gain
#    replays (lylatherm verdict).
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-runs/verdict}
BUDGET=${BUDGET:-600000}
FAMILY=(LyLATherm-Changing-v0 LyLATherm-Noisy-v0 LyLATherm-Disturbed-v2)

# Only the two newest checkpoints of a run are kept: the run folders stay small enough to be
# committed (runs/verdict is in the repository), so a later session or machine resumes them.
KEEP=(--keep-checkpoints 2)

# The best combination of a search as lylatherm train flags.
flags() {
    python3 -c 'import json, sys
best = json.load(open(sys.argv[1]))["best"]["hyperparameters"]
print(" ".join(f"--{k.replace(\"_\", \"-\")} {v}" for k, v in best.items()))' "$RUNS/search-$1/search.json"
}
# PPO's grid reaches 3e-3: in an earlier search the best of 1e-4, 3e-4 and 1e-3 was the largest.
python3 scripts/hyperparameter_search.py --task LyLATherm-Changing-v0 --algo ppo \
    --grid learning_rate=1e-4,3e-4,1e-3,3e-3 n_steps=128,256 --out "$RUNS/search-ppo"
PPO=$(flags ppo)
for task in "${FAMILY[@]}"; do
    lylatherm train --task "$task" --algo ppo $PPO --seeds 0 1 2 3 4 --timesteps "$BUDGET" "${KEEP[@]}" \
        --out "$RUNS/ppo-$task"
done
lylatherm train --task LyLATherm-v0 --algo ppo $PPO --seeds 0 1 2 --timesteps "$BUDGET" "${KEEP[@]}" \
    --out "$RUNS/ppo-LyLATherm-v0"
for task in "${FAMILY[@]}"; do
    lylatherm train --task "$task" --algo ppo $PPO --set weight_noise=false --seeds 0 1 2 --timesteps "$BUDGET" \
        "${KEEP[@]}" --out "$RUNS/ppo-gain-$task"
done

python3 scripts/hyperparameter_search.py --task LyLATherm-Changing-v0 --algo sac \
    --grid learning_rate=1e-4,3e-4,1e-3 --out "$RUNS/search-sac"
SAC=$(flags sac)
lylatherm train --task LyLATherm-Changing-v0 --algo sac $SAC --seeds 0 1 2 --timesteps "$BUDGET" "${KEEP[@]}" \
    --out "$RUNS/sac-LyLATherm-Changing-v0"

lylatherm verdict "$RUNS"/ppo-LyLATherm-*/seed-* "$RUNS"/sac-*/seed-* --out results/verdict
lylatherm verdict "$RUNS"/ppo-gain-*/seed-* --out results/verdict-gain
