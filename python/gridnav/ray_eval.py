"""``cargo xtask eval`` over Ray workers: a suite cut into shards, each evaluated by the
``xtask`` binary on a Ray worker (the NN policy loads its checkpoint there), the shards'
``episodes.csv`` merged into the ``episodes.csv`` and ``summary.json`` that ``eval`` writes
on one machine, byte for byte (docs/scale.md)::

    import gridnav.ray_eval
    gridnav.ray_eval.evaluate_sharded("datasets/detection-100.json", "weighted:1,greedy,oracle", shards=2)

Every node needs the ``xtask`` binary (``cargo build --release -p xtask``) at ``xtask`` and
the files the command names (the suite is written into shard files beside the output).
Importing this module needs Ray (``pip install "ray[rllib]"``).
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import tempfile

from . import _gridnav

#: Where ``cargo build --release -p xtask`` puts the binary, from the repository's root.
XTASK = os.environ.get("GRIDNAV_XTASK", "target/release/xtask")


def _run_shard(xtask: str, arguments: list[str], shard_suite: str, out_dir: str) -> str:
    """One shard's ``eval``: its ``episodes.csv`` text (raises with ``eval``'s error line)."""
    command = [xtask, "eval", "--suite", shard_suite, "--out-dir", out_dir, *arguments]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}: {done.stderr.strip().splitlines()[-1]}")
    return pathlib.Path(out_dir, "episodes.csv").read_text()


def evaluate_sharded(
    suite,
    policies: str,
    shards: int = 2,
    *,
    out_dir="results/eval-sharded",
    reference: str | None = None,
    checkpoint=None,
    controller: str | None = None,
    episodes: int | None = None,
    xtask: str = XTASK,
    address: str | None = None,
) -> dict:
    """Evaluates ``policies`` on the suite file ``suite`` (its first ``episodes`` seeds) in
    ``shards`` Ray tasks and writes ``OUT_DIR/episodes.csv`` and ``OUT_DIR/summary.json`` as
    ``cargo xtask eval --suite SUITE --policies POLICIES`` does; returns the summary. Joins
    the Ray cluster at ``address`` (a local Ray by default, or the one already initialised)."""
    import ray

    if isinstance(shards, bool) or not isinstance(shards, int) or shards < 1:
        raise ValueError(f"shards must be a positive int, not {shards!r}")
    suite_path = pathlib.Path(suite)
    whole = json.loads(suite_path.read_text())
    seeds = whole["seeds"][:episodes] if episodes else whole["seeds"]
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # Ray workers need not start in this folder: paths that exist here go as absolute ones.
    if pathlib.Path(xtask).exists():
        xtask = str(pathlib.Path(xtask).resolve())
    if checkpoint is not None and pathlib.Path(checkpoint).exists():
        checkpoint = pathlib.Path(checkpoint).resolve()
    arguments = ["--policies", policies]
    for flag, value in (("--reference", reference), ("--checkpoint", checkpoint), ("--controller", controller)):
        if value is not None:
            arguments += [flag, os.fspath(value)]
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    task = ray.remote(_run_shard)
    pending = []
    for k in range(min(shards, len(seeds))):
        part = dict(whole, seeds=_gridnav.shard_seeds(seeds, k, shards))
        shard_suite = out / "shards" / f"{k}.json"
        shard_suite.parent.mkdir(parents=True, exist_ok=True)
        shard_suite.write_text(json.dumps(part))
        pending.append((f"shard {k}", task.remote(xtask, arguments, str(shard_suite.resolve()), str((out / "shards" / str(k)).resolve()))))
    texts = [(origin, ray.get(ref)) for origin, ref in pending]
    csv, summary = _gridnav.merge_evaluations(os.fspath(suite_path), policies, texts, reference, episodes)
    for name, text in (("episodes.csv", csv), ("summary.json", summary)):
        with tempfile.NamedTemporaryFile("w", dir=out, delete=False, suffix=".tmp") as f:
            f.write(text)
        os.replace(f.name, out / name)
    return json.loads(summary)
