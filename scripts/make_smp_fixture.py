#!/usr/bin/env python3
"""Writes the U-Net's PyTorch parity fixture, crates/unet/tests/fixtures/smp-seeded/.

PyTorch's segmentation_models_pytorch U-Net (resnet34 encoder, 6 input channels, one class,
sigmoid), loaded with the seeded weights of `gridnav_unet::seeded` (rebuilt here with numpy,
value for value), run on a fixed batch shaped like the mental map's layers:

  io.safetensors  input      f32 [2,6,64,64]  M_O in {0, 0.5, 1}, small counts, binary terrain,
                                              sparse targets, a one-hot agent
                  logits     f32 [2,1,64,64]  eval-mode output before the sigmoid
                  output     f32 [2,1,64,64]  eval-mode output (after the sigmoid)
                  target     f32 [2,1,64,64]  a training target in [0, 1]
                  mask       f32 [2,1,64,64]  1 where the loss counts
                  train_loss f32 [1]          masked RMSE of a train-mode forward (batch statistics):
                                              sqrt(sum(mask (output - target)^2) / sum(mask))
                  grad.<key> f32 ...          its gradient for seven parameters
                  (metadata: torch and smp versions, the seed, the SHA-256 of the weights)
  keys.txt        every state_dict key with its dtype and shape

Pinned: torch 2.15, segmentation-models-pytorch 0.6.0, safetensors, numpy. Run from the
repository root:

  python -m venv .torch && .torch/bin/pip install "torch==2.15.*" "segmentation-models-pytorch==0.6.0" safetensors numpy
  .torch/bin/python scripts/make_smp_fixture.py
"""
import argparse
import hashlib
import json
import os
import sys

import numpy as np

GOLDEN = 0x9E3779B97F4A7C15
MASK64 = (1 << 64) - 1
FIXTURE_SEED = 1
BATCHES_TRACKED = 10
GRAD_KEYS = [
    "encoder.conv1.weight",
    "encoder.layer1.0.conv1.weight",
    "encoder.layer4.2.bn2.weight",
    "decoder.blocks.3.conv1.0.weight",
    "decoder.blocks.4.conv2.0.weight",
    "segmentation_head.0.weight",
    "segmentation_head.0.bias",
]


def fnv1a(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & MASK64
    return h


def mix(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def draws(name: str, seed: int, count: int, center: float, half: float) -> np.ndarray:
    """gridnav_unet::seeded::draws: center + half (2u - 1) in float32."""
    key = fnv1a(name.encode()) ^ ((seed * GOLDEN) & MASK64)
    with np.errstate(over="ignore"):
        i = np.arange(1, count + 1, dtype=np.uint64)
        z = mix(np.uint64(key) + i * np.uint64(GOLDEN))
    u = (z >> np.uint64(40)).astype(np.float32) / np.float32(16777216.0)
    return (u * np.float32(2.0) - np.float32(1.0)) * np.float32(half) + np.float32(center)


def value_range(name, shape, batch_norms):
    is_norm = any(name.startswith(p) for p in batch_norms)
    if name.endswith("running_var"):
        return 1.25, 0.75
    if is_norm and name.endswith("weight"):
        return 1.0, 0.5
    if len(shape) == 4:
        fan_in = shape[1] * shape[2] * shape[3]
        return 0.0, float(np.float32(np.sqrt(4.5 / fan_in)))
    return 0.0, 0.1


def seeded_state_dict(keys_shapes, seed):
    batch_norms = [k[: -len("running_mean")] for k, _ in keys_shapes if k.endswith("running_mean")]
    out = {}
    for name, shape in keys_shapes:
        if name.endswith("num_batches_tracked"):
            continue
        center, half = value_range(name, shape, batch_norms)
        out[name] = draws(name, seed, int(np.prod(shape)), center, half).reshape(shape)
    return out


def weights_sha256(tensors) -> str:
    h = hashlib.sha256()
    for name in sorted(tensors):
        h.update(name.encode())
        h.update(np.ascontiguousarray(tensors[name], dtype="<f4").tobytes())
    return h.hexdigest()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="crates/unet/tests/fixtures/smp-seeded")
    p.add_argument("--self-check", action="store_true", help="print the generator's test values and exit")
    a = p.parse_args()
    if a.self_check:
        print(hex(int(mix(np.array([GOLDEN], dtype=np.uint64))[0])), hex(fnv1a(b"a")))
        print(draws("x", 1, 3, 1.25, 0.75))
        return

    import torch
    import segmentation_models_pytorch as smp
    from safetensors.torch import save_file

    torch.set_num_threads(2)
    model = smp.Unet(encoder_name="resnet34", encoder_weights=None, in_channels=6, classes=1, activation="sigmoid")
    sd = model.state_dict()
    keys_shapes = [(k, list(v.shape)) for k, v in sd.items()]
    seeded = seeded_state_dict(keys_shapes, FIXTURE_SEED)
    new_sd = {}
    for k, v in sd.items():
        if k.endswith("num_batches_tracked"):
            new_sd[k] = torch.tensor(BATCHES_TRACKED, dtype=torch.int64)
        else:
            new_sd[k] = torch.from_numpy(seeded[k].copy())
    model.load_state_dict(new_sd, strict=True)

    g = torch.Generator().manual_seed(1)
    occ = torch.randint(0, 3, (2, 1, 64, 64), generator=g).float() / 2
    path = torch.poisson(torch.full((2, 1, 64, 64), 0.3), generator=g)
    ter = torch.randint(0, 2, (2, 2, 64, 64), generator=g).float()
    tgt = torch.poisson(torch.full((2, 1, 64, 64), 0.05), generator=g)
    agent = torch.zeros(2, 1, 64, 64)
    agent[0, 0, 20, 30] = 1
    agent[1, 0, 40, 10] = 1
    x = torch.cat([occ, path, ter, tgt, agent], dim=1).contiguous()
    target = torch.rand(2, 1, 64, 64, generator=g)
    mask = (torch.rand(2, 1, 64, 64, generator=g) < 0.7).float()

    model.eval()
    with torch.no_grad():
        y = model(x)
        logits = model.segmentation_head[0](model.decoder(model.encoder(x)))
    assert torch.allclose(torch.sigmoid(logits), y, atol=1e-6)

    model.train()
    model.zero_grad()
    pred = model(x)
    loss = torch.sqrt(((pred - target) ** 2 * mask).sum() / mask.sum())
    loss.backward()
    named = dict(model.named_parameters())
    io = {
        "input": x,
        "output": y.contiguous(),
        "logits": logits.contiguous(),
        "target": target,
        "mask": mask,
        "train_loss": loss.detach().reshape(1),
    }
    for k in GRAD_KEYS:
        io["grad." + k] = named[k].grad.detach().contiguous().clone()
    meta = {
        "model": "smp.Unet(encoder_name='resnet34', encoder_weights=None, in_channels=6, classes=1, activation='sigmoid')",
        "torch": torch.__version__.split("+")[0],
        "smp": smp.__version__,
        "seed": str(FIXTURE_SEED),
        "weights_sha256": weights_sha256(seeded),
    }
    os.makedirs(a.out, exist_ok=True)
    save_file(io, os.path.join(a.out, "io.safetensors"), metadata=meta)
    with open(os.path.join(a.out, "keys.txt"), "w") as f:
        f.write("# key\tdtype\tshape  (state_dict of %s)\n" % meta["model"])
        for k, v in new_sd.items():
            f.write(f"{k}\t{str(v.dtype).replace('torch.', '')}\t{list(v.shape)}\n")
    print(json.dumps({
        "entries": len(new_sd),
        "params": sum(p.numel() for p in model.parameters()),
        "train_loss": loss.item(),
        "logits_mean": logits.mean().item(),
        "logits_std": logits.std().item(),
        "output_mean": y.mean().item(),
        "output_std": y.std().item(),
        "weights_sha256": meta["weights_sha256"],
    }))


if __name__ == "__main__":
    sys.exit(main())
