#!/usr/bin/env python3
"""PyTorch's side of `cargo xtask bench unet --compare-torch`.

Times segmentation_models_pytorch's Unet(resnet34, in_channels=6, classes=1, sigmoid) exactly
as gridnav's `bench unet` times its own model: 64 x 64 inputs shaped like mental-map layers,
one warm-up step, then the median of --steps timed steps per configuration, in milliseconds
per sample. A training step is forward, masked RMSE, backward and Adam (lr 1e-3); inference
is an eval-mode forward under torch.inference_mode().

Prints one JSON line: {"backend": "torch <version>", "threads": N, "train": {"1": ms, ...},
"infer": {"1": ms, ...}}. Exits with status 3 and a one-line reason on stderr when torch or
segmentation_models_pytorch cannot be imported, so the caller can say so and go on.
"""
import argparse
import json
import statistics
import sys
import time


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batches", default="1,8,32", help="training batch sizes")
    p.add_argument("--infer-batches", default="1,32", help="inference batch sizes")
    p.add_argument("--steps", type=int, default=5, help="timed steps per configuration")
    p.add_argument("--threads", type=int, default=2, help="torch.set_num_threads")
    a = p.parse_args()
    try:
        import torch
        import segmentation_models_pytorch as smp
    except Exception as e:  # ImportError, or a broken install
        print(f"PyTorch with segmentation_models_pytorch is not importable: {e}", file=sys.stderr)
        sys.exit(3)

    torch.set_num_threads(a.threads)
    torch.manual_seed(0)

    def inputs(b):
        # The same deterministic patterns as xtask/src/bench.rs.
        n = b * 6 * 64 * 64
        i = torch.arange(n, dtype=torch.int64)
        x = ((i * 2654435761) % 5).float().mul(0.25).reshape(b, 6, 64, 64)
        j = torch.arange(b * 4096, dtype=torch.int64)
        t = ((j * 40503) % 101).float().div(100.0).reshape(b, 1, 64, 64)
        m = ((j * 7919) % 10 < 7).float().reshape(b, 1, 64, 64)
        return x, t, m

    def model():
        return smp.Unet(encoder_name="resnet34", encoder_weights=None, in_channels=6, classes=1,
                        activation="sigmoid")

    def timed(step, b):
        times = []
        for k in range(a.steps + 1):
            start = time.perf_counter()
            step()
            if k > 0:
                times.append((time.perf_counter() - start) * 1e3 / b)
        return statistics.median(times)

    train = {}
    for b in [int(s) for s in a.batches.split(",") if s]:
        net = model().train()
        opt = torch.optim.Adam(net.parameters(), lr=1e-3)
        x, t, m = inputs(b)

        def step():
            opt.zero_grad(set_to_none=True)
            out = net(x)
            loss = torch.sqrt((m * (out - t) ** 2).sum() / m.sum())
            loss.backward()
            opt.step()

        train[str(b)] = timed(step, b)
    infer = {}
    for b in [int(s) for s in a.infer_batches.split(",") if s]:
        net = model().eval()
        x, _, _ = inputs(b)

        def step():
            with torch.inference_mode():
                net(x)

        infer[str(b)] = timed(step, b)
    version = torch.__version__.split("+")[0]
    # The instruction set ATen's CPU kernels dispatch to (oneDNN and MKL follow the same CPU).
    capability = torch.backends.cpu.get_cpu_capability()
    print(json.dumps({"backend": f"torch {version} ({capability})", "threads": torch.get_num_threads(),
                      "train": train, "infer": infer}))


if __name__ == "__main__":
    main()
