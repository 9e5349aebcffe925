"""Compares what two backends made of the same work, for scripts/gpu_check.sh (standard
library only):

    python3 scripts/compare_backends.py losses A/metrics.csv B/metrics.csv
    python3 scripts/compare_backends.py outputs A.safetensors B.safetensors

`losses`: two training runs of one config, step by step: the training loss and, where
validated, the validation losses of the weights and of their average. `outputs`: two `infer`
outputs (the f32 tensor `output`), element by element.
"""

import array
import csv
import json
import struct
import sys


COLUMNS = ("train_loss", "val_loss", "val_loss_average")


def losses(path):
    """Per logged step, its step number and the losses of COLUMNS (None where not logged)."""
    with open(path, newline="") as f:
        return [
            (int(r["step"]), [float(r[c]) if r.get(c) else None for c in COLUMNS])
            for r in csv.DictReader(f)
        ]


def compare_losses(a_path, b_path):
    a, b = losses(a_path), losses(b_path)
    if not a or len(a) != len(b):
        sys.exit(f"error: {a_path} has {len(a)} steps, {b_path} {len(b)}")
    for i, ((step, la), (_, lb)) in enumerate(zip(a, b)):
        for column, x, y in zip(COLUMNS, la, lb):
            if x is None and y is None:
                continue
            if x is None or y is None:
                sys.exit(f"error: step {step}: {column} logged by one run only")
            # The first training loss is one forward pass from the same weights; after an
            # Adam step the weights differ by float32 rounding, amplified where a gradient is
            # near zero.
            tolerance = 1e-4 if i == 0 else 1e-2
            print(f"step {step}: {column} {x:.6f} and {y:.6f}")
            if abs(x - y) > tolerance * abs(x):
                sys.exit(f"error: step {step}: {column} differs by more than {tolerance:g} relative")
    print("the same losses step by step")


def tensor(path, name):
    with open(path, "rb") as f:
        (size,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(size))
        info = header[name]
        if info["dtype"] != "F32":
            sys.exit(f"error: {path}: `{name}` is {info['dtype']}, not F32")
        start, end = info["data_offsets"]
        f.seek(8 + size + start)
        values = array.array("f")
        values.frombytes(f.read(end - start))
        return info["shape"], values


def compare_outputs(a_path, b_path, tolerance=5e-4):
    (sa, a), (sb, b) = tensor(a_path, "output"), tensor(b_path, "output")
    if sa != sb:
        sys.exit(f"error: shapes {sa} and {sb}")
    worst = max(abs(x - y) for x, y in zip(a, b))
    print(f"outputs {sa}: largest difference {worst:.2e}")
    if worst > tolerance:
        sys.exit(f"error: the outputs differ by more than {tolerance:g}")


def main():
    if len(sys.argv) != 4 or sys.argv[1] not in ("losses", "outputs"):
        sys.exit(__doc__)
    {"losses": compare_losses, "outputs": compare_outputs}[sys.argv[1]](sys.argv[2], sys.argv[3])


if __name__ == "__main__":
    main()
