"""gridnav.evaluate runs the library code of `cargo xtask eval`: the same summary, number for
number, and clear errors."""

from __future__ import annotations

import json

import pytest

import gridnav
from conftest import ROOT, xtask

SUITE = ROOT / "datasets" / "detection-val.json"
POLICIES = "weighted:0,weighted:1,greedy,belief:0.1,nn-perfect,oracle"


def test_the_summary_is_the_command_lines(tmp_path):
    ours = gridnav.evaluate(SUITE, POLICIES, episodes=6)
    cli = json.loads(
        xtask(
            "eval", "--suite", str(SUITE), "--episodes", "6", "--policies", POLICIES,
            "--json", "--out-dir", str(tmp_path),
        )
    )
    assert ours == cli
    assert ours["reference"] == "weighted:1"
    assert [p["name"] for p in ours["policies"]] == POLICIES.split(",")
    assert all(len(p["steps"]) == 6 for p in ours["policies"])


def test_a_named_reference_and_a_controller_are_used():
    summary = gridnav.evaluate(SUITE, "greedy,nn-perfect@paper", episodes=2, reference="greedy")
    assert summary["reference"] == "greedy"
    greedy = summary["policies"][0]
    assert greedy["paired"]["geometric_mean_ratio"] == 1.0
    assert summary["policies"][1]["name"] == "nn-perfect@paper"


@pytest.mark.parametrize(
    "kwargs, error, words",
    [
        ({"policies": "nn,greedy"}, ValueError, "cargo xtask eval"),
        ({"policies": "gready"}, ValueError, "gready"),
        ({"policies": "greedy", "reference": "oracle"}, ValueError, "reference"),
        ({"policies": "greedy", "episodes": 0}, ValueError, "at least 1"),
        ({"policies": "greedy", "episodes": 1.5}, TypeError, "int"),
        ({"policies": "nn-perfect", "controller": "paper/gamma=2"}, ValueError, "gamma"),
    ],
)
def test_bad_arguments_say_what_is_wrong(kwargs, error, words):
    with pytest.raises(error, match=words):
        gridnav.evaluate(SUITE, **kwargs)


def test_a_missing_suite_names_the_file(tmp_path):
    with pytest.raises(OSError, match="nowhere.json"):
        gridnav.evaluate(tmp_path / "nowhere.json", "greedy")
