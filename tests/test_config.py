"""Configuration: ``--set``-style overrides and the system presets of SPEC §6."""

from __future__ import annotations

import json

import pytest

from hgrail.config import SYSTEMS, AgentConfig, ConfigError, ExperimentConfig, apply_overrides, system_config


# --- apply_overrides -------------------------------------------------------------------------------
def test_dotted_string_overrides():
    base = ExperimentConfig()
    cfg = apply_overrides(base, {
        "agent.experts.n_candidates": "10",
        "agent.goal_selector.tau": "0.5",
        "agent.max_trial_steps": "33",
        "scenario": "icdl2022-reach",
        "image_noise": "3",
        "seed": "7",
    })
    assert cfg.agent.experts.n_candidates == 10 and type(cfg.agent.experts.n_candidates) is int
    assert cfg.agent.goal_selector.tau == 0.5 and type(cfg.agent.goal_selector.tau) is float
    assert cfg.agent.max_trial_steps == 33
    assert cfg.scenario == "icdl2022-reach"
    assert cfg.image_noise == 3.0 and type(cfg.image_noise) is float
    assert cfg.seed == 7
    # a copy: the original is untouched, and the other settings are kept
    assert base.agent.experts.n_candidates == 20 and base.scenario == "rldm2025-tabletop"
    assert cfg.agent.experts.certainty_threshold == base.agent.experts.certainty_threshold
    assert cfg.agent.subgoal_selector == base.agent.subgoal_selector


def test_non_string_values_pass_through():
    cfg = apply_overrides(AgentConfig(), {"experts.n_candidates": 5, "use_state_selector": False})
    assert cfg.experts.n_candidates == 5 and cfg.use_state_selector is False


def test_overrides_apply_in_order():
    cfg = apply_overrides(ExperimentConfig(), {"epochs": "10"})
    cfg = apply_overrides(cfg, {"epochs": "12"})
    assert cfg.epochs == 12


@pytest.mark.parametrize(("text", "value"), [
    ("true", True), ("True", True), ("TRUE", True), ("1", True), ("yes", True),
    ("false", False), ("False", False), ("0", False), ("no", False), ("NO", False),
])
def test_bool_parsing(text, value):
    cfg = apply_overrides(ExperimentConfig(), {"agent.use_state_selector": text,
                                               "agent.use_motivation_selector": text})
    assert cfg.agent.use_state_selector is value
    assert cfg.agent.use_motivation_selector is value


@pytest.mark.parametrize("text", ["maybe", "", "2", "on?"])
def test_bool_parsing_rejects(text):
    with pytest.raises(ConfigError, match="use_state_selector"):
        apply_overrides(ExperimentConfig(), {"agent.use_state_selector": text})


@pytest.mark.parametrize(("key", "name"), [
    ("agent.experts.n_candidate", "n_candidate"),
    ("nope", "nope"),
    ("agent.nope.tau", "nope"),
    ("agent.goal_selector.temperature", "temperature"),
])
def test_unknown_key(key, name):
    with pytest.raises(ConfigError, match=name) as err:
        apply_overrides(ExperimentConfig(), {key: "1"})
    assert key in str(err.value)


@pytest.mark.parametrize(("key", "value"), [
    ("agent.experts.n_candidates", "abc"),
    ("epochs", "abc"),
    ("epochs", "1.5"),
    ("agent.goal_selector.beta", "fast"),
    ("agent.experts.learning_rate", "nan"),
    ("agent.goal_selector.tau", "inf"),
])
def test_wrong_type(key, value):
    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        apply_overrides(ExperimentConfig(), {key: value})


@pytest.mark.parametrize(("key", "value"), [
    ("agent.experts.n_candidates", "-1"),
    ("agent.experts.n_candidates", "0"),
    ("epochs", "-5"),
    ("eval_every", "0"),
    ("image_noise", "-1"),
    ("agent.max_trial_steps", "0"),
    ("agent.goal_selector.beta", "-0.1"),
    ("agent.motivation_selector.tau", "0"),
    ("agent.subgoal_selector.gamma", "1.0"),
    ("agent.subgoal_selector.mode", "sideways"),
    ("agent.competence.window", "1"),
    ("agent.goal_discovery.pixel_threshold", "-3"),
    ("agent.goal_matching.same_goal_iou", "0"),
])
def test_invalid_value(key, value):
    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        apply_overrides(ExperimentConfig(), {key: value})


def test_group_and_scalar_misuse():
    with pytest.raises(ConfigError, match="agent"):
        apply_overrides(ExperimentConfig(), {"agent": "hgrail"})
    with pytest.raises(ConfigError, match="epochs"):
        apply_overrides(ExperimentConfig(), {"epochs.x": "1"})


def test_config_error_is_value_error():
    assert issubclass(ConfigError, ValueError)


def test_experiment_config_json_round_trip():
    cfg = apply_overrides(ExperimentConfig(), {"agent.experts.n_candidates": "10", "system": "s-gd"})
    data = json.loads(cfg.to_json())
    assert data["agent"]["experts"]["n_candidates"] == 10
    assert data["system"] == "s-gd"


# --- system presets (SPEC §6) ----------------------------------------------------------------------
EXPECTED_SWITCHES = {
    "hgrail": (True, True),
    "s-gd": (True, False),
    "rnd-gd": (False, False),
    "icdl2022": (False, False),  # the authors' ICDL-2022 code had neither
}


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_system_switches(name):
    cfg = system_config(name)
    assert isinstance(cfg, AgentConfig)
    motivation, state = EXPECTED_SWITCHES.get(name, (True, True))  # ablations are H-GRAIL variants
    assert cfg.use_motivation_selector is motivation
    assert cfg.use_state_selector is state


def test_paper_systems_present():
    assert {"hgrail", "s-gd", "rnd-gd"} <= set(SYSTEMS)


def test_paper_systems_differ_only_in_switches():
    base = system_config("hgrail")
    assert base == AgentConfig()
    for name in ("s-gd", "rnd-gd"):
        cfg = system_config(name)
        assert cfg.experts == base.experts and cfg.subgoal_selector == base.subgoal_selector
        assert cfg.goal_selector == base.goal_selector and cfg.motivation_selector == base.motivation_selector


def test_ablation_presets():
    assert system_config("hgrail-fixed-temperature").subgoal_selector.mode == "fixed"
    assert system_config("hgrail-flat").subgoal_selector.mode == "flat"
    assert system_config("hgrail-random-goal").goal_selector.mode == "random"


def test_unknown_system():
    with pytest.raises(ConfigError, match="grail-9000"):
        system_config("grail-9000")


@pytest.mark.parametrize("first, env, threads", [("numpy, hgrail", {}, 1), ("hgrail, numpy", {}, 1),
                                                 ("numpy, hgrail", {"OPENBLAS_NUM_THREADS": "2"}, 2)])
def test_blas_runs_one_thread_unless_the_environment_says_otherwise(first, env, threads):
    """Whatever was imported first; an explicit setting wins (a threaded BLAS only spins on tiny matrices)."""
    import os
    import subprocess
    import sys

    clean = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    code = f"import {first}, threadpoolctl; print(max(i['num_threads'] for i in threadpoolctl.threadpool_info()))"
    out = subprocess.run([sys.executable, "-c", code], env=clean | env, capture_output=True, text=True, check=True)
    assert int(out.stdout) == min(threads, os.cpu_count() or 1)  # OpenBLAS starts no more threads than cores
