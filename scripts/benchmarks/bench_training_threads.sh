#!/bin/bash
# Interleaved A/B of training throughput: lylatherm train (LyLATherm-v0, 12288 steps, 8 envs), one
# run alone and two side by side (seeds 0 and 1), the installed package (python3) against a
# baseline interpreter with another build installed (for example a venv of 7cedf0a).
#
#   bash scripts/benchmarks/bench_training_threads.sh /path/to/baseline/bin/python [rounds]
#
# Prints env steps/s per run from each run's training.json (docs/engine.md, "Threads for training").
set -u
BASE=${1:?give the baseline interpreter}
ROUNDS=${2:-2}
NEW=python3
out=$(mktemp -d)
run() { # python tag seed
  (cd / && $1 -m lylatherm_env train --timesteps 12288 --num-envs 8 --seed $3 --out $out/$2 --no-progress --force > $out/$2.log 2>&1)
}
for round in $(seq 1 $ROUNDS); do
  for who in new base; do
    py=$NEW; [ $who = base ] && py=$BASE
    run $py ${who}_alone_$round 0
    run $py ${who}_pair_${round}_a 0 & run $py ${who}_pair_${round}_b 1 & wait
  done
done
for f in $out/*/training.json; do
  python3 -c "import json; m = json.load(open('$f')); print('$f'.split('/')[-2], round(m['env_steps_per_s'], 1))"
done
rm -rf "$out"
