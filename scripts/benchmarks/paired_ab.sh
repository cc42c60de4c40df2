#!/usr/bin/env bash
# Paired A/B timing for a noisy VM: two commands run at the same time, one per core, swapping
# cores every round, so both see the same spells of the machine. Prints each round's two
# figures (the "<x> us/step" each command prints) and the mean, min and max ratio B/A.
# Usage: scripts/benchmarks/paired_ab.sh ROUNDS "COMMAND A" "COMMAND B"
#   e.g. scripts/benchmarks/paired_ab.sh 10 "/tmp/old/profile_step S1 300000" "target/release/examples/profile_step S1 300000"
set -euo pipefail
rounds=$1 a=$2 b=$3
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
figure() { grep -o '[0-9.]* us/step' "$1" | tail -1 | cut -d' ' -f1; }
for r in $(seq "$rounds"); do
  if (( r % 2 )); then ca=1 cb=0; else ca=0 cb=1; fi
  taskset -c $ca bash -c "$a" > "$out/a" & pa=$!
  taskset -c $cb bash -c "$b" > "$out/b" & pb=$!
  wait $pa $pb
  echo "$(figure "$out/a") $(figure "$out/b")"
done | awk '{print; r = $2 / $1; s += r; n++; if (n == 1 || r < lo) lo = r; if (n == 1 || r > hi) hi = r}
  END {printf "B/A mean %.3f (min %.3f, max %.3f) over %d rounds\n", s / n, lo, hi, n}'
