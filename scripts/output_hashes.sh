#!/usr/bin/env bash
# The hashes of what the commands output, to show that a change of structure changed no
# result: `eval --json` (hand-written rows on 30 maps, and `nn` on 8), `sweep --json` (20 maps
# per theta), and a 4-step `train` run (the step, stream position and losses of its
# checkpoint, and its weights, averages and kept average exported as safetensors: burnpack
# files carry burn's random parameter ids, so the weights are compared by value).
# Run it at two commits and compare the lines. Usage: scripts/output_hashes.sh [OUT]
# (default results/output-hashes); XTASK may name a built binary (default: cargo xtask).
# About 3 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results/output-hashes}
if [ -n "${XTASK:-}" ]; then x() { "$XTASK" "$@"; }; else x() { cargo xtask "$@"; }; fi
rm -rf "$out" && mkdir -p "$out"
hash() { sha256sum "$1" | cut -c1-16; }
x eval --episodes 30 --policies weighted:-1,weighted:0,weighted:1,greedy,oracle,belief:0.1,nn-perfect \
  --json --out-dir "$out/eval" > "$out/eval.json" 2>/dev/null
x eval --episodes 8 --policies nn,weighted:1 --json --out-dir "$out/eval-nn" > "$out/eval-nn.json" 2>/dev/null
x sweep --episodes 20 --json --out-dir "$out/sweep" > "$out/sweep.json" 2>/dev/null
cat > "$out/short.toml" <<'TOML'
steps = 4
batch = 2
log_every = 1
validate_every = 2
checkpoint_every = 2
validation_samples = 2
validation_seeds = [9000]
keep_averages = [2]
[generator]
workers = 2
shuffle_buffer = 8
queue = 4
TOML
x train --config "$out/short.toml" --out "$out/train" > /dev/null 2>&1
for f in eval.json eval/episodes.csv eval-nn.json sweep.json sweep/episodes.csv train/checkpoint/state.json; do
  echo "$(hash "$out/$f")  $f"
done
# The losses of metrics.csv without its timing columns (samples per second, label wait).
cut -d, -f1-3,6- "$out/train/metrics.csv" > "$out/train-losses.csv"
echo "$(hash "$out/train-losses.csv")  train/metrics.csv (losses, lr, gradient norms)"
for m in checkpoint checkpoint/average averages/2; do
  x export --checkpoint "$out/train/$m" --out "$out/$(echo "$m" | tr / -).safetensors" > /dev/null
  echo "$(hash "$out/$(echo "$m" | tr / -).safetensors")  train/$m (tensors)"
done
