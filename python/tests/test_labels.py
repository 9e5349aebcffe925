"""LabelStream hands out what `cargo xtask generate` writes for the same seed."""

from __future__ import annotations

import json
import struct

import numpy as np

import gridnav
from conftest import xtask


def read_safetensors(path):
    raw = path.read_bytes()
    (length,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + length])
    data = raw[8 + length :]
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        assert meta["dtype"] == "F32"
        start, end = meta["data_offsets"]
        out[name] = np.frombuffer(data[start:end], dtype="<f4").reshape(meta["shape"])
    return out


def test_batches_equal_cargo_xtask_generate(tmp_path):
    path = tmp_path / "samples.safetensors"
    xtask("generate", "--samples", "12", "--seed", "5", "--out", str(path))
    cli = read_safetensors(path)
    stream = gridnav.LabelStream(seed=5, batch=4)
    batches = [next(stream) for _ in range(3)]
    assert stream.position == 12
    for k, name in enumerate(["input", "target", "mask"]):
        ours = np.concatenate([b[k] for b in batches])
        assert ours.dtype == np.float32
        np.testing.assert_array_equal(ours, cli[name])


def test_shapes_and_the_mask_is_where_the_map_is_not_wall():
    inputs, target, mask = next(iter(gridnav.LabelStream(seed=1, batch=2)))
    assert inputs.shape == (2, 6, 64, 64) and target.shape == mask.shape == (2, 1, 64, 64)
    np.testing.assert_array_equal(mask[:, 0], (inputs[:, 0] != 0).astype(np.float32))
    assert ((target >= 0) & (target <= 1)).all()
