"""Shared helpers: the command line to compare against, built by `cargo test --release`."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def xtask_command() -> list:
    """The gridnav command line: $GRIDNAV_XTASK, else the workspace's release build, else
    `cargo run --release -p xtask`."""
    explicit = os.environ.get("GRIDNAV_XTASK")
    if explicit:
        return [explicit]
    built = ROOT / "target" / "release" / "xtask"
    if built.exists():
        return [str(built)]
    if shutil.which("cargo") is None:
        pytest.skip("neither GRIDNAV_XTASK, target/release/xtask nor cargo is available")
    return ["cargo", "run", "--release", "--quiet", "-p", "xtask", "--"]


def xtask(*args: str) -> str:
    """Runs a subcommand from the repository root and returns its standard output."""
    done = subprocess.run(
        xtask_command() + list(args), cwd=ROOT, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise AssertionError(f"xtask {' '.join(args)} failed: {done.stderr.strip()}")
    return done.stdout


def xtask_json(*args: str):
    return json.loads(xtask(*args))
