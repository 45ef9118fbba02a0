#!/usr/bin/env bash
# Every result a refactoring must leave unchanged, into one folder: every scene of configs/
# (the paper's, the demo, motion, hysteresis, Fig. 6 by continuation), a map, the Argand
# loci, and the JSON of simulate, stability and continue. Compare two such folders with
#   python scripts/compare_stores.py BEFORE AFTER
#   scripts/behaviour_snapshot.sh [out/snapshot]        (about 10 minutes on 2 cores)
set -euo pipefail
source "$(dirname "$0")/_venv.sh"
out="${1:-out/snapshot}"
mkdir -p "$out"
# The commands without --modes converge by default; --paper keeps them at the paper's N = 4
# (the numbers an earlier snapshot holds). The converged scenes (*_converged.yaml) are left
# out: they take longer than the rest together.
paper="${PAPER---paper}"
for scene in configs/*.yaml; do
  name=$(basename "$scene" .yaml)
  case "$name" in *_converged) continue ;; esac
  echo "== $name"
  hmspipe sweep "$scene" -o "$out/$name.h5" --force --quiet > /dev/null
done
hmspipe stability $paper --beta 0.05:0.3:6 --P 0:40:3 --n uniform,5 -o "$out/map.h5" --force > /dev/null
hmspipe stability $paper --P 40 --argand --U-range 0:14:57 -o "$out/argand.h5" --force > /dev/null
hmspipe simulate $paper --U 12 --json > "$out/simulate_u12.json"
hmspipe simulate $paper --U 14 --P 40 --json > "$out/simulate_u14_p40.json"
hmspipe simulate $paper --U 14 --P 40 --n 5 --json > "$out/simulate_u14_p40_n5.json"
hmspipe simulate --U 14 --P 40 --target 1e-3 --json --quiet > "$out/simulate_target.json"
hmspipe simulate $paper --U 14 --P 40 -o "$out/case.h5" --force > /dev/null
hmspipe stability $paper --beta 0.142 --json > "$out/stability.json"
hmspipe stability --P 40 --n 5 --target 1e-4 --json > "$out/stability_target.json"
hmspipe continue $paper --U 6:9 --P 40 --json --quiet -o "$out/continue.h5" --force > "$out/continue.json"
echo "== done: $out"
