#!/usr/bin/env python3
"""How far PyTorch's own float32 reference gradients are from PyTorch's float64 ones.

Loads the U-Net's parity fixture (crates/unet/tests/fixtures/smp-seeded/, its seeded weights
rebuilt by scripts/make_smp_fixture.py's generator) or another reference folder with smp's
weights.safetensors and io.safetensors, recomputes the train-mode
masked RMSE and its gradients with smp's model in float32 and in float64, and prints the
relative L2 distance of the stored float32 reference gradients to each. Needs torch,
segmentation_models_pytorch and safetensors; a diagnostic, not part of the test suite.
Compare the float64 column with what crates/unet/tests/gradients_f64.rs prints for
gridnav's float64 gradients against the same reference.
Usage: python scripts/grad_check_torch.py [REFERENCE_DIR]
"""
import os
import sys
import torch
import segmentation_models_pytorch as smp
from safetensors.torch import load_file

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_smp_fixture  # noqa: E402

FIXTURE = "crates/unet/tests/fixtures/smp-seeded"
ref = sys.argv[1] if len(sys.argv) > 1 else FIXTURE
torch.set_num_threads(2)
io = load_file(f"{ref}/io.safetensors")
if os.path.exists(f"{ref}/weights.safetensors"):
    weights = load_file(f"{ref}/weights.safetensors")
else:
    model = smp.Unet(encoder_name="resnet34", encoder_weights=None, in_channels=6, classes=1, activation="sigmoid")
    shapes = [(k, list(v.shape)) for k, v in model.state_dict().items()]
    seeded = make_smp_fixture.seeded_state_dict(shapes, make_smp_fixture.FIXTURE_SEED)
    weights = {k: (torch.tensor(make_smp_fixture.BATCHES_TRACKED) if k.endswith("num_batches_tracked")
                   else torch.from_numpy(seeded[k].copy())) for k, _ in shapes}
keys = [k[5:] for k in io if k.startswith("grad.")]


def grads(dtype):
    model = smp.Unet(encoder_name="resnet34", encoder_weights=None, in_channels=6, classes=1,
                     activation="sigmoid")
    model.load_state_dict(weights, strict=True)
    model = model.to(dtype).train()
    x, t, m = (io[n].to(dtype) for n in ("input", "target", "mask"))
    p = model(x)
    loss = torch.sqrt(((p - t) ** 2 * m).sum() / m.sum())
    loss.backward()
    named = dict(model.named_parameters())
    return loss.item(), {k: named[k].grad.detach().double() for k in keys}


loss32, g32 = grads(torch.float32)
loss64, g64 = grads(torch.float64)
print(f"train loss: reference {io['train_loss'].item():.8f}, float32 {loss32:.8f}, float64 {loss64:.8f}")
print(f"{'parameter':36} {'ref vs f32 rerun':>17} {'ref vs f64':>11}")
for k in sorted(keys):
    r = io["grad." + k].double()
    d32 = ((r - g32[k]).norm() / r.norm()).item()
    d64 = ((r - g64[k]).norm() / r.norm()).item()
    print(f"{k:36} {d32:17.3e} {d64:11.3e}")
