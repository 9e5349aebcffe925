#!/usr/bin/env bash
# The GPU backends without a GPU: installs Mesa's software Vulkan driver (lavapipe) where no
# Vulkan driver is installed, then runs the U-Net's GPU checks on burn's wgpu backend (eval
# output and gradients against PyTorch's reference, the folded network and one training step
# against burn-flex; crates/unet/tests/parity.rs, module `gpu`), a short `train` on wgpu
# against the same run on flex, `infer` with the shipped model against flex, and compiles
# the `cuda` backend's libraries. On a machine
# with a GPU the same script runs the checks there: GRIDNAV_TEST_BACKEND=cuda for CUDA, or a
# wgpu adapter picked by CUBECL_WGPU_DEFAULT_DEVICE (without a GPU it is set to Cpu, which
# wgpu's adapter list gives to lavapipe).
#
#   scripts/gpu_check.sh
#
# On 2 CPU cores: about 20 minutes once the crates are built (lavapipe runs the five GPU tests
# in about 10); building wgpu's crates, and CUDA's, takes about 15 minutes each the first time.
set -euo pipefail
cd "$(dirname "$0")/.."

backend=${GRIDNAV_TEST_BACKEND:-wgpu}
if [ "$backend" = wgpu ] && ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1; then
    echo "== installing Mesa's lavapipe (software Vulkan)"
    sudo=""
    [ "$(id -u)" = 0 ] || sudo=sudo
    $sudo apt-get update -qq
    $sudo apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
fi
if [ "$backend" = wgpu ] && [ -z "${CUBECL_WGPU_DEFAULT_DEVICE:-}" ] && ! command -v nvidia-smi >/dev/null; then
    export CUBECL_WGPU_DEFAULT_DEVICE=Cpu
fi
# A software GPU spends minutes autotuning kernels nobody will time: keep the defaults.
export CUBECL_AUTOTUNE_LEVEL=${CUBECL_AUTOTUNE_LEVEL:-minimal}
# The Vulkan loader complains on every start where no session set this (a headless machine).
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR=$(mktemp -d)
    export XDG_RUNTIME_DIR
fi

echo "== the U-Net on $backend against PyTorch's reference and flex"
cargo test --release -p gridnav-unet --features "$backend" --test parity gpu -- --test-threads 1

echo "== train on $backend: the same short run as on flex"
out=target/gpu-check
rm -rf "$out"
mkdir -p "$out"
# Two steps of two samples, validated on two: small enough for a software GPU.
printf '%s\n' 'steps = 2' 'batch = 2' 'log_every = 1' 'validate_every = 1000' \
    'checkpoint_every = 1000' 'validation_samples = 2' '[generator]' 'workers = 2' \
    'shuffle_buffer = 16' > "$out/train.toml"
for b in flex "$backend"; do
    cargo run --release -q -p xtask --features "$backend" -- train --backend "$b" \
        --config "$out/train.toml" --out "$out/$b" 2>&1 | tail -1
done
python3 scripts/compare_backends.py losses "$out/flex/metrics.csv" "$out/$backend/metrics.csv"

echo "== infer on $backend: the shipped model on the same inputs as on flex"
cargo run --release -q -p xtask --features "$backend" -- generate --samples 2 --seed 5 \
    --out "$out/input.safetensors" | tail -1
for b in flex "$backend"; do
    cargo run --release -q -p xtask --features "$backend" -- infer --backend "$b" \
        --checkpoint checkpoints/unet --input "$out/input.safetensors" --out "$out/infer-$b.safetensors"
done
python3 scripts/compare_backends.py outputs "$out/infer-flex.safetensors" "$out/infer-$backend.safetensors"

if [ "$backend" != cuda ]; then
    # Every crate of the cuda build compiled to machine code, the libraries only: linking an
    # executable needs cubecl-llvm's LLVM bundle, which its build script downloads from
    # GitHub (DOCS_RS skips that download and the native part).
    echo "== the cuda backend compiles"
    DOCS_RS=1 cargo build --release -p gridnav-trainer --features cuda --lib
fi
echo "gpu_check: all passed on $backend"
