#!/usr/bin/env bash
# Instructions per inner step of the paper preset, counted by valgrind's callgrind: the count of
# a 20,000-step run minus that of a 10,000-step run, over 10,000. Unlike timings on a shared VM,
# the figure is exact and repeats. Usage: [INGREDIENT=adaptive] scripts/benchmarks/count_instructions.sh [S1 S2 S3 S4]
# (INGREDIENT: one of profile_step's, e.g. sensor or adaptive; default none)
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -q -p lylatherm-core --example profile_step
bin=target/release/examples/profile_step
ingredient="${INGREDIENT:-none}"
count() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" "$ingredient" 2>&1 | sed -n 's/.*Collected : //p'; }
for case in "${@:-S1 S2}"; do
  for c in $case; do
    short=$(count "$c" 10000)
    long=$(count "$c" 20000)
    echo "$c ($ingredient): $(( (long - short) / 10000 )) instructions per inner step"
  done
done
