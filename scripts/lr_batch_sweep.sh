#!/usr/bin/env bash
# The learning-rate and batch-size sweep behind the shipped model's second stage. Six short
# runs from the same weights (INIT, by default the first stage's weight average) on the same
# label stream, each on the same budget of samples (9,600 by default) with a cosine schedule
# and a warm-up of 800 samples (one at a constant rate instead); prints the validation loss (masked RMSE on 200 detection-val
# samples) of the raw weights and of their short moving average at every validation step,
# and writes summary.csv. (From fresh weights, pass INIT = none: but every run then sits on
# the plateau the U-Net leaves only after ~500-1,000 steps, validation loss ~0.3 for all;
# such a sweep needs tens of thousands of samples per run.)
#
#   scripts/lr_batch_sweep.sh [OUT_DIR] [SAMPLES] [INIT]
#
# Defaults: OUT_DIR = results/lr-sweep, SAMPLES = 9600, INIT = the stage-1 average of
# `git show 2d011b9:checkpoints/unet` restored into results/lr-sweep/init. Each run is a
# normal run folder (metrics.csv, train.json, checkpoint/); a finished run is not run again.
set -euo pipefail
out=${1:-results/lr-sweep}
samples=${2:-9600}
init=${3:-}
mkdir -p "$out"
cargo build --release -p xtask --quiet
bin=target/release/xtask
if [ -z "$init" ]; then
  # The stage-1 weight average, as shipped at commit 2d011b9 (121,600 samples).
  init="$out/init"
  if [ ! -f "$init/manifest.json" ]; then
    mkdir -p "$init"
    for f in manifest.json model.bpk; do git show "2d011b9:checkpoints/unet/$f" >"$init/$f"; done
  fi
fi
init_args=()
[ "$init" != none ] && init_args=(--init "$init")

# name lr batch schedule
runs=(
  "lr1e-4-b32 1e-4 32 cosine"
  "lr3e-4-b32 3e-4 32 cosine"
  "lr1e-3-b32 1e-3 32 cosine"
  "lr3e-4-b16 3e-4 16 cosine"
  "lr3e-4-b64 3e-4 64 cosine"
  "const3e-4-b32 3e-4 32 constant"
)
for r in "${runs[@]}"; do
  read -r name lr batch schedule <<<"$r"
  steps=$((samples / batch))
  warmup=$((800 / batch))
  every=$((3200 / batch))
  dir="$out/$name"
  if [ -f "$dir/checkpoint/state.json" ] && grep -q "\"step\": $steps," "$dir/checkpoint/state.json"; then
    echo "$name: done already"
    continue
  fi
  cat >"$out/$name.toml" <<EOF
steps = $steps
batch = $batch
lr = $lr
ema_decay = 0.98
log_every = $((every / 4))
validate_every = $every
checkpoint_every = $every

[schedule]
$(if [ "$schedule" = cosine ]; then printf 'kind = "cosine"\nwarmup = %s\nfinal_fraction = 0.05' "$warmup"; else echo 'kind = "constant"'; fi)

[generator]
seed = 3
workers = 16
EOF
  echo "$name: $steps steps of $batch, lr $lr, $schedule"
  rm -rf "$dir"
  "$bin" train --config "$out/$name.toml" "${init_args[@]}" --out "$dir" >"$out/$name.log" 2>&1
done

# summary: the raw weights' validation loss at each validation step, by samples seen
python3 - "$out" "${runs[@]}" <<'EOF'
import csv, sys
out, runs = sys.argv[1], sys.argv[2:]
rows = []
for r in runs:
    name, lr, batch, _ = r.split()
    with open(f"{out}/{name}/metrics.csv") as f:
        m = list(csv.DictReader(f))
    vals = [(int(x["step"]) * int(batch), float(x["val_loss"]), float(x["val_loss_average"]))
            for x in m if x["val_loss"]]
    rows.append((name, lr, batch, vals))
with open(f"{out}/summary.csv", "w") as f:
    f.write("run,lr,batch,samples,val_loss,val_loss_average\n")
    for name, lr, batch, vals in rows:
        for s, v, a in vals:
            f.write(f"{name},{lr},{batch},{s},{v:.5f},{a:.5f}\n")
print("run          lr     batch  " + "  ".join(f"{s:>7}" for s, _, _ in rows[0][3]))
for name, lr, batch, vals in rows:
    print(f"{name:12} {lr:6} {batch:>5}  " + "  ".join(f"{v:7.4f}" for _, v, _ in vals))
EOF
