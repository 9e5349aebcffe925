"""gridnav.ray_eval: a suite cut into shards evaluated on local Ray workers and merged gives
``cargo xtask eval``'s ``episodes.csv`` and ``summary.json`` byte for byte; the merge refuses
missing and repeated episodes. Skipped where Ray is not installed (CI does not install it)
or the ``xtask`` binary is not built (``cargo build --release -p xtask``)."""

from __future__ import annotations

import pathlib
import subprocess

import pytest

import gridnav

ROOT = pathlib.Path(__file__).resolve().parents[2]
XTASK = ROOT / "target" / "release" / "xtask"
SUITE = ROOT / "datasets" / "ladder-find-16.json"
POLICIES = "weighted:1,greedy,random,oracle"


def test_the_merge_refuses_missing_and_repeated_episodes():
    csv = "policy,seed,steps,terminated,truncated,oracle_steps,oracle_ratio\nweighted:1,300000,9,true,false,9,1.0000\n"
    with pytest.raises(ValueError, match="no shard has policy weighted:1 on seed 300001"):
        gridnav._gridnav.merge_evaluations(str(SUITE), "weighted:1", [("a", csv)], None, 2)
    with pytest.raises(ValueError, match="in another shard too"):
        gridnav._gridnav.merge_evaluations(str(SUITE), "weighted:1", [("a", csv), ("b", csv)], None, 1)
    with pytest.raises(ValueError, match="shard 3 of 2"):
        gridnav._gridnav.shard_seeds([1, 2, 3], 3, 2)


def test_a_sharded_evaluation_is_evals_byte_for_byte(tmp_path):
    pytest.importorskip("ray")
    if not XTASK.exists():
        pytest.skip("the xtask binary is not built (cargo build --release -p xtask)")
    import ray

    import gridnav.ray_eval

    whole = tmp_path / "whole"
    subprocess.run(
        [str(XTASK), "eval", "--suite", str(SUITE), "--episodes", "12", "--policies", POLICIES, "--out-dir", str(whole)],
        check=True,
        capture_output=True,
    )
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        sharded = tmp_path / "sharded"
        summary = gridnav.ray_eval.evaluate_sharded(SUITE, POLICIES, shards=3, episodes=12, out_dir=sharded, xtask=str(XTASK))
    finally:
        ray.shutdown()
    assert summary["episodes"] == 12
    for name in ("episodes.csv", "summary.json"):
        assert (sharded / name).read_bytes() == (whole / name).read_bytes(), name
