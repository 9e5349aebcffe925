"""gridnav.Controller is Algorithm 1 as the Rust evaluation runs it: fed the teacher's own
destination map it is `nn-perfect`, episode for episode, and it checks what it is given."""

from __future__ import annotations

import json

import numpy as np
import pytest

import gridnav
from conftest import ROOT

SUITE = ROOT / "datasets" / "detection-val.json"


def controlled_steps(spec: str, seeds, scenario_file) -> list:
    steps = []
    for seed in seeds:
        env = gridnav.GridNavEnv(str(scenario_file))
        controller = gridnav.Controller(spec)
        env.reset(seed=seed)
        while True:
            x = controller.network_input(env)
            assert x.shape == (6, 64, 64) and x.dtype == np.float32
            action = controller.act(env, controller.teacher_prediction(env))
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                steps.append(info["steps"])
                break
    return steps


@pytest.mark.parametrize("spec", ["paper/walk=128", "paper/walk=128/belief=0.1"])
def test_fed_the_teachers_map_it_is_nn_perfect_episode_for_episode(tmp_path, spec):
    suite = json.loads(SUITE.read_text())
    scenario_file = tmp_path / "scenario.json"
    scenario_file.write_text(json.dumps(suite["scenario"]))
    seeds = suite["seeds"][:4]
    rust = gridnav.evaluate(SUITE, f"nn-perfect@{spec}", episodes=4)["policies"][0]["steps"]
    assert controlled_steps(spec, seeds, scenario_file) == rust


def test_on_other_detection_curves_it_weighs_evidence_as_eval_does(tmp_path):
    """The belief filter reads the scenario's curves in the controller and in `eval` alike
    (crates/policies/tests/value_map.rs checks `run` against eval's lockstep run)."""
    suite = json.loads(SUITE.read_text())
    detection = suite["scenario"]["detection"]
    detection["meadow"]["true_a"], detection["forest"]["true_a"] = 2.0, 1.0
    detection["false_alarm_peak"] = 0.95
    suite["seeds"] = suite["seeds"][:4]
    suite_file, scenario_file = tmp_path / "suite.json", tmp_path / "scenario.json"
    suite_file.write_text(json.dumps(suite))
    scenario_file.write_text(json.dumps(suite["scenario"]))
    spec = "paper/walk=128/belief=0.1"
    rust = gridnav.evaluate(suite_file, f"nn-perfect@{spec}")["policies"][0]["steps"]
    assert controlled_steps(spec, suite["seeds"], scenario_file) == rust


def test_a_new_episode_starts_the_controller_afresh():
    env = gridnav.GridNavEnv("detection")
    controller = gridnav.Controller()
    runs = []
    for _ in range(2):
        env.reset(seed=11)
        actions = []
        for _ in range(30):
            a = controller.act(env, controller.teacher_prediction(env))
            actions.append(a)
            env.step(a)
        runs.append(actions)
    assert runs[0] == runs[1]


def test_input_scaling_multiplies_the_path_and_target_layers():
    env = gridnav.GridNavEnv("detection")
    env.reset(seed=3)
    for _ in range(20):
        env.step(1)
    controller = gridnav.Controller()
    raw = controller.network_input(env)
    scaled = controller.network_input(env, {"path": 0.5, "targets": 2.0})
    np.testing.assert_array_equal(scaled[1], raw[1] * 0.5)
    np.testing.assert_array_equal(scaled[4], raw[4] * 2.0)
    np.testing.assert_array_equal(np.delete(scaled, [1, 4], axis=0), np.delete(raw, [1, 4], axis=0))


def test_bad_specs_predictions_and_environments_are_clear_errors():
    with pytest.raises(ValueError, match="controller `paper/gamma=x`"):
        gridnav.Controller("paper/gamma=x")
    with pytest.raises(TypeError):
        gridnav.Controller(3)
    # One prediction per step: averaging over turned inputs is refused, not silently skipped.
    with pytest.raises(ValueError, match="symmetries=8"):
        gridnav.Controller("paper/walk=128/symmetries=8")
    env = gridnav.GridNavEnv("detection")
    controller = gridnav.Controller()
    with pytest.raises(RuntimeError, match="reset"):
        controller.network_input(env)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \[64, 64\]"):
        controller.act(env, np.zeros((32, 32), dtype=np.float32))
    with pytest.raises(TypeError, match="GridNavEnv"):
        controller.act(object(), np.zeros((64, 64), dtype=np.float32))


RESIDUAL_INPUT = {"layers": "standing", "teacher": "belief:0.01", "scaling": {"path": 1.0, "targets": 1.0}}


def test_a_residual_models_input_ends_in_its_teachers_map(tmp_path):
    """A residual student's input (a manifest's `input` block) is the paper's six layers,
    the standing layer `C_T` and the teacher's own `D'`: fed that last layer, the controller
    is `eval`'s flawless student of that teacher, episode for episode."""
    suite = json.loads(SUITE.read_text())
    scenario_file = tmp_path / "scenario.json"
    scenario_file.write_text(json.dumps(suite["scenario"]))
    seeds = suite["seeds"][:3]
    spec = "paper/walk=128"
    steps = []
    for seed in seeds:
        env = gridnav.GridNavEnv(str(scenario_file))
        controller = gridnav.Controller(spec, RESIDUAL_INPUT)
        assert controller.channels == 8
        assert controller.layer_names == [*gridnav.INPUT_LAYERS, "C_T", "D'_belief:0.01"]
        env.reset(seed=seed)
        while True:
            x = controller.network_input(env)
            assert x.shape == (8, 64, 64) and x.dtype == np.float32
            assert x[6:].min() >= 0.0 and x[6:].max() <= 1.0  # C_T and D' are in [0, 1]
            np.testing.assert_array_equal(x[:6], gridnav.Controller(spec).network_input(env))
            _, _, terminated, truncated, info = env.step(controller.act(env, x[7]))
            if terminated or truncated:
                steps.append(info["steps"])
                break
    rust = gridnav.evaluate(SUITE, f"nn-perfect:belief:0.01@{spec}", episodes=3)["policies"][0]["steps"]
    assert steps == rust


def test_a_settled_input_needs_no_prediction(tmp_path):
    """With the level gate (a residual student of `bayes:3` over `belief:0.01`), where no
    candidate stands below the likeliest the controller decides on the teacher layer and reads
    no prediction: fed zeros there and the teacher layer elsewhere, it walks the episodes of
    an ungated controller fed the teacher layer every step. Both kinds of step occur."""
    suite = json.loads(SUITE.read_text())
    scenario_file = tmp_path / "scenario.json"
    scenario_file.write_text(json.dumps(suite["scenario"]))
    settled = unsettled = 0
    for seed in suite["seeds"][:4]:
        env, again = gridnav.GridNavEnv(str(scenario_file)), gridnav.GridNavEnv(str(scenario_file))
        gated = gridnav.Controller(input={**RESIDUAL_INPUT, "level_gate": True})
        plain = gridnav.Controller(input=RESIDUAL_INPUT)
        env.reset(seed=seed)
        again.reset(seed=seed)
        while True:
            x, y = gated.network_input(env), plain.network_input(again)
            np.testing.assert_array_equal(x, y)
            assert plain.needs_prediction(again)
            if gated.needs_prediction(env):
                unsettled += 1
                action = gated.act(env, x[7])
            else:
                settled += 1
                action = gated.act(env, np.zeros((64, 64), np.float32))
            assert action == plain.act(again, y[7])
            _, _, terminated, truncated, _ = env.step(action)
            again.step(action)
            if terminated or truncated:
                break
    assert settled > 0 and unsettled > 0, (settled, unsettled)


def test_a_manifests_input_block_is_read_from_new_and_older_manifests(tmp_path):
    assert gridnav.model_input(ROOT / "checkpoints" / "unet")["layers"] in ("paper", "standing", "evidence")
    older = tmp_path / "manifest.json"
    older.write_text(json.dumps({"input_scaling": {"path": 0.5, "targets": 2.0}}))
    assert gridnav.model_input(tmp_path) == {"layers": "paper", "scaling": {"path": 0.5, "targets": 2.0}}
    with pytest.raises(ValueError, match="input"):
        gridnav.model_input({"architecture": {}})
    with pytest.raises(ValueError, match="input `"):
        gridnav.Controller("paper", {"layers": "nine"})
    env = gridnav.GridNavEnv("detection")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="without input_scaling"):
        gridnav.Controller("paper", RESIDUAL_INPUT).network_input(env, {"path": 0.5, "targets": 1.0})
