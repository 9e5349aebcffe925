#!/usr/bin/env python3
"""Compares two U-Net checkpoint folders tensor by tensor: exports each with `xtask export`
(smp state_dict names; XTASK may name a built binary, default `cargo xtask`), then prints how
many tensors differ, the largest absolute and relative differences and the tensors they are
in. Burnpack files carry burn's random parameter ids, so two runs that made the same weights
still differ as files: this compares the values.
Needs numpy and safetensors. Usage: scripts/compare_checkpoints.py A B [--top N]"""
import argparse, os, shlex, subprocess, sys, tempfile

import numpy as np
from safetensors.numpy import load_file

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("a")
p.add_argument("b")
p.add_argument("--top", type=int, default=5, help="how many of the most different tensors to name")
args = p.parse_args()
xtask = shlex.split(os.environ.get("XTASK", "cargo xtask"))
with tempfile.TemporaryDirectory() as tmp:
    tensors = []
    for i, folder in enumerate((args.a, args.b)):
        out = os.path.join(tmp, f"{i}.safetensors")
        subprocess.run(xtask + ["export", "--checkpoint", folder, "--out", out], check=True,
                       stdout=subprocess.DEVNULL)
        tensors.append(load_file(out))
a, b = tensors
if a.keys() != b.keys():
    print(f"different tensors: only in A {sorted(a.keys() - b.keys())}, only in B {sorted(b.keys() - a.keys())}")
    sys.exit(1)
rows = []
for k in sorted(a):
    x, y = a[k].astype(np.float64), b[k].astype(np.float64)
    if x.shape != y.shape:
        print(f"{k}: shapes {x.shape} and {y.shape}")
        sys.exit(1)
    diff = float(np.abs(x - y).max()) if x.size else 0.0
    scale = float(np.abs(x).max()) if x.size else 0.0
    rows.append((diff, diff / scale if scale > 0 else diff, k, scale))
differ = [r for r in rows if r[0] > 0]
print(f"{len(rows)} tensors, {len(differ)} differ")
for diff, rel, k, scale in sorted(differ, reverse=True)[: args.top]:
    print(f"  {k}: max |A - B| {diff:.3e} (max |A| {scale:.3e}, relative {rel:.3e})")
sys.exit(0)
