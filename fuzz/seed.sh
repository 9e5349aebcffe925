#!/usr/bin/env bash
# Makes the binary seed inputs of the model-file fuzz targets from the shipped checkpoint
# (this project's own weights): the first 64 KiB of its burnpack file (a real header, cut
# data) and of its smp export. Run from the repository root after a release build.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p fuzz/seeds/burnpack fuzz/seeds/smp_weights
ck=$(ls -d checkpoints/*/ | head -1)
head -c 65536 "$ck/model.bpk" > fuzz/seeds/burnpack/shipped-head.bpk
tmp=$(mktemp -d)
target/release/xtask export --checkpoint "$ck" --out "$tmp/shipped.safetensors" >/dev/null
head -c 65536 "$tmp/shipped.safetensors" > fuzz/seeds/smp_weights/shipped-head.safetensors
rm -rf "$tmp"
echo "seeds in fuzz/seeds/burnpack and fuzz/seeds/smp_weights"
