#!/usr/bin/env bash
# Rebuilds the shipped model (checkpoints/unet) from nothing, as it was made:
#   stage 1: configs/stage1.toml from fresh weights (seed 0), 3,800 steps of 32; the shipped
#            run's total was changed six times while it ran (its cosine re-stretched at those
#            steps, see the config), and so it is here: --stop-at each step, then --resume with
#            the new total;
#   stage 2: configs/stage2.toml from stage 1's weight average (seed 1), the 11,800-step
#            schedule, stopped at step 1,000, whose weight average is kept and stored in
#            float16 (the model shipped before the symmetry fine-tune);
#   stage 3: configs/symmetry.toml from that float16 model (seed 12): 2,000 steps on the
#            label stream turned by the grid's eight symmetries, the weight average at step
#            2,000 stored in float16 (the model shipped before the residual student);
#   stage 4: configs/residual.toml from that model (seed 18): the residual student of
#            bayes:3 (eight input layers, the eighth belief:0.01's D'), its 2,400-step
#            schedule stopped at step 1,200, whose weight average is kept and stored in
#            float16.
# Usage: scripts/rebuild_shipped.sh [OUT]   (default results/rebuild; 256,000 samples: on the 2
# cores of an AMD EPYC, about 2 h 45 min alone and 4 h beside other work, BENCHMARKS.md and
# checkpoints/README.md). XTASK may name a built xtask
# binary (default: cargo xtask). A stage already done is skipped, so the script can be rerun
# after an interruption (a stopped stage resumes).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results/rebuild}
if [ -n "${XTASK:-}" ]; then x() { "$XTASK" "$@"; }; else x() { cargo xtask "$@"; }; fi
step_of() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["step"])' "$1/checkpoint/state.json" 2>/dev/null || echo 0; }

s1=$out/stage1
# (total steps, the step it ran to under that total), in order; the last runs to its end.
plan="3800:56 4200:654 3000:840 2700:990 4800:1430 4400:2035 3800:3800"
for leg in $plan; do
  total=${leg%%:*}; until=${leg##*:}
  at=$(step_of "$s1")
  [ "$at" -ge "$until" ] && continue
  stop=(); [ "$until" -lt "$total" ] && stop=(--stop-at "$until")
  if [ "$at" -eq 0 ] && [ ! -d "$s1/checkpoint" ]; then
    x train --config configs/stage1.toml --out "$s1" --steps "$total" "${stop[@]}"
  else
    x train --resume "$s1" --steps "$total" "${stop[@]}"
  fi
done

s2=$out/stage2
if [ ! -d "$s2/averages/1000" ]; then
  if [ -d "$s2/checkpoint" ]; then
    x train --resume "$s2" --stop-at 1000 --keep-averages 1000
  else
    x train --config configs/stage2.toml --init "$s1/checkpoint/average" --seed 1 --out "$s2" \
      --stop-at 1000 --keep-averages 1000
  fi
fi
[ -d "$out/stage2-model" ] || x convert --checkpoint "$s2/averages/1000" --precision f16 --out "$out/stage2-model"

s3=$out/stage3
if [ ! -d "$s3/averages/2000" ]; then
  if [ -d "$s3/checkpoint" ]; then
    x train --resume "$s3"
  else
    x train --config configs/symmetry.toml --init "$out/stage2-model" --seed 12 --out "$s3"
  fi
fi
[ -d "$out/stage3-model" ] || x convert --checkpoint "$s3/averages/2000" --precision f16 --out "$out/stage3-model"

s4=$out/stage4
if [ ! -d "$s4/averages/1200" ]; then
  if [ -d "$s4/checkpoint" ]; then
    x train --resume "$s4" --stop-at 1200
  else
    x train --config configs/residual.toml --init "$out/stage3-model" --seed 18 --out "$s4" --stop-at 1200
  fi
fi
x convert --checkpoint "$s4/averages/1200" --precision f16 --out "$out/model"
echo "rebuilt: $out/model (compare with checkpoints/unet)"
