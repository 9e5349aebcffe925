#!/usr/bin/env python3
"""Attribute `perf script -F tid,ip,sym --no-demangle` samples of `cargo xtask bench unet` to
the U-Net's operations.

Record with
    perf record -e cpu-clock -F 499 --call-graph dwarf,16384 -o perf.data \
        target/release/xtask bench unet --batches 32 --infer-batches 1 --unet-steps 1
    perf script -i perf.data -F tid,ip,sym --no-demangle > script.txt
    python3 scripts/profile_by_op.py script.txt

A rayon worker's sample whose stack names no operation is charged to the operation the main
thread was in last (the main thread sleeps while the workers run its parallel jobs). Samples of model set-up
(random initialisation) and of the inference part (after the first BatchNorm fold) are
left out of the training table.
"""
import collections
import sys

RULES = [  # (substring of a frame, operation), tried frame by frame from the leaf up
    ("gemm_f32", "conv: GEMM (forward and both backward products)"),
    ("gemm_common", "conv: GEMM (forward and both backward products)"),
    ("transform_filters", "conv: Winograd filter transform"),
    ("transform_input", "conv: Winograd input transform"),
    ("transform_output", "conv: Winograd output transform"),
    ("pull_back_output_gradient", "conv: Winograd output-gradient transform"),
    ("weight_gradient", "conv: Winograd weight gradient, other"),
    ("input_gradient", "conv: Winograd input gradient, other"),
    ("im2col", "conv: im2col"),
    ("scatter_output", "conv: Winograd output scatter"),
    ("Epilogue", "conv: epilogue (residual addition, ReLU)"),
    ("gemm_conv2d", "conv: other (output allocation, bias, layout)"),
    ("col2im", "conv: col2im"),
    ("gemm_conv6kernel7forward", "conv: output scatter"),
    ("gemm_conv::kernel::forward", "conv: output scatter"),
    ("gemm_conv6kernel8backward", "conv: gradient gather, bias gradient"),
    ("gemm_conv::kernel::backward", "conv: gradient gather, bias gradient"),
    ("gridnav_generator", "label workers (teacher, queues, shuffle)"),
    ("WeightAverage", "weight average update"),
    ("gradient_norm", "gradient clipping (the norm)"),
    ("scale_gradients", "gradient clipping (the scaling)"),
    ("checkpoint", "checkpoint writing"),
    ("FusedAdam", "Adam"),
    ("adam", "Adam"),
    ("masked_rmse", "loss"),
    ("batch_norm_train_backward", "BatchNorm backward"),
    ("batch_norm", "BatchNorm forward"),
    ("BatchNorm", "BatchNorm forward"),
    ("max_pool", "max-pool"),
    ("upsample2x", "upsampling and concatenation"),
    ("interpolate", "upsampling"),
    ("float_cat", "concatenation"),
    ("relu", "ReLU"),
    ("burn_autodiff", "other backward (BatchNorm, ReLU, pool, upsample, concat)"),
    ("TensorData6random", "set-up"),
    ("initializer", "set-up"),
    ("Param$LT$T$GT$11initialized", "set-up"),
]


IDLE = ("sched_yield", "yield_now", "futex", "no_work_found", "sleep")


def classify(frames):
    if any(key in f for f in frames[:4] for key in IDLE):
        return "idle: rayon worker waiting"
    for f in frames:
        for key, op in RULES:
            if key in f:
                return op
    return None


def main(path):
    samples = []
    with open(path) as fh:
        tid, frames = None, []
        for line in fh:
            if not line.strip():
                continue
            if not line.startswith("\t"):  # a sample's header: its thread id
                if tid is not None:
                    samples.append((tid, frames))
                tid, frames = line.split()[0], []
            else:
                frames.append(line.strip())
        if tid is not None:
            samples.append((tid, frames))
    main_tid = samples[0][0]
    train = collections.Counter()
    infer = collections.Counter()
    last = "unattributed"
    in_inference = False
    for tid, frames in samples:
        text = " ".join(frames)
        if "fold_batch_norm" in text:
            in_inference = True
        op = classify(frames)
        if tid == main_tid and op is not None and not op.startswith("idle"):
            last = op
        if op is None:
            op = last
        if op == "set-up" or "fold_batch_norm" in text:
            continue
        (infer if in_inference else train)[op] += 1
    for name, counter in (("training step", train), ("inference", infer)):
        total = sum(counter.values())
        if not total:
            continue
        print(f"{name}: {total} samples")
        for op, n in counter.most_common():
            print(f"  {100 * n / total:5.1f}%  {op}")


if __name__ == "__main__":
    main(sys.argv[1])
