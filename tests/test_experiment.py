"""The experiment driver and the run folder (SPEC §7): rows, phase schedule, determinism."""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import RunResult, run_experiment, scaled_phase_starts
from hgrail.experiment.storage import TABLES, write_run
from hgrail.scenarios import load_scenario

SCENARIOS = ["rldm2025-tabletop", "icdl2022-reach"]
SYSTEMS = ["hgrail", "s-gd", "rnd-gd"]
EPOCHS, EVAL_EVERY, EVAL_EPOCHS = 20, 10, 2


def make_config(scenario: str, system: str, seed: int = 0, **kw) -> ExperimentConfig:
    fields = {"epochs": EPOCHS, "eval_every": EVAL_EVERY, "eval_epochs": EVAL_EPOCHS} | kw
    agent = system_config(system)
    if scenario == "icdl2022-reach":
        # Known limitation (docs/architecture.md): the heading is not perceived on the plane, so the learned
        # world model's product features fit noise and novelty search stops discovering; the documented
        # remedy for a learned model there is the linear one.
        agent = apply_overrides(agent, {"experts.world_model_interactions": False})
    return ExperimentConfig(scenario=scenario, system=system, seed=seed, agent=agent, **fields)


@cache
def short_run(scenario: str, system: str, seed: int = 0) -> RunResult:
    return run_experiment(make_config(scenario, system, seed))


RUNS = [(sc, sy) for sc in SCENARIOS for sy in SYSTEMS]


@pytest.mark.parametrize(("scenario", "system"), RUNS)
def test_epoch_rows(scenario, system):
    result = short_run(scenario, system)
    sc = load_scenario(scenario)
    starts = scaled_phase_starts(sc, EPOCHS)
    assert len(result.epochs) == EPOCHS
    assert [r["epoch"] for r in result.epochs] == list(range(EPOCHS))
    assert set(result.epochs[0]) == set(TABLES["epochs"])
    max_trials = system_config(system).max_trials_per_epoch
    for r in result.epochs:
        assert r["phase"] == max(i for i, s in enumerate(starts) if s <= r["epoch"])
        assert r["motivation"] in ("discovery", "competence")
        assert 1 <= r["trials"] <= max_trials
        assert r["steps"] >= r["trials"]
        assert r["discovered"] >= 0
        if r["motivation"] == "discovery":
            assert r["goal"] == -1 and not r["success"]
        else:
            assert r["goal"] >= 0
    known = 0
    for r in result.epochs:
        if system == "rnd-gd":
            # no Motivation Selector: competence epochs once a goal is known, pure exploration before
            assert r["motivation"] == ("competence" if known else "discovery")
        if system != "hgrail":
            assert r["start_state"] == 0
        known += r["discovered"]
    discoveries = [e for e in result.events if e["kind"] == "discovery"]
    assert len(discoveries) == known
    assert result.env_steps >= sum(r["steps"] for r in result.epochs)


@pytest.mark.parametrize(("scenario", "system"), RUNS)
def test_evaluation_rows(scenario, system):
    result = short_run(scenario, system)
    sc = load_scenario(scenario)
    starts = scaled_phase_starts(sc, EPOCHS)
    eval_epochs = list(range(0, EPOCHS + 1, EVAL_EVERY))
    assert sorted({r["epoch"] for r in result.evaluation}) == eval_epochs
    for epoch in eval_epochs:
        phase = max(i for i, s in enumerate(starts) if s <= min(epoch, EPOCHS - 1))
        rows = [r for r in result.evaluation if r["epoch"] == epoch]
        present = [g.name for g in sc.goals if sc.goal_present(g, phase)]
        assert [r["goal"] for r in rows] == present  # every present goal once, in scenario order
        for r in rows:
            assert set(r) == set(TABLES["evaluation"])
            assert r["phase"] == phase
            assert 0.0 <= r["score"] <= 1.0
            assert (r["score"] * EVAL_EPOCHS) == pytest.approx(round(r["score"] * EVAL_EPOCHS))
            if r["agent_goal"] == -1:
                assert r["score"] == 0.0  # an undiscovered goal scores 0
    # absent goals are not evaluated: G1 after the tabletop change, G6 before it
    if scenario == "rldm2025-tabletop":
        assert {r["goal"] for r in result.evaluation if r["phase"] == 0} == {"G1", "G2", "G3", "G4", "G5"}
        assert {r["goal"] for r in result.evaluation if r["phase"] == 1} == {"G2", "G3", "G4", "G5", "G6"}


@pytest.mark.parametrize(("scenario", "system"), RUNS)
def test_events_and_goal_map(scenario, system):
    result = short_run(scenario, system)
    sc = load_scenario(scenario)
    starts = scaled_phase_starts(sc, EPOCHS)
    assert starts[0] == 0 and all(0 < s < EPOCHS for s in starts[1:])
    changes = [(e["epoch"], e["phase"]) for e in result.events if e["kind"] == "scenario_change"]
    assert changes == [(s, i) for i, s in enumerate(starts)]
    if scenario == "rldm2025-tabletop":
        assert starts == [0, 10]  # 750 of 1500 -> 10 of 20
    else:
        assert starts == [0, 7]  # 1001 of 3000 -> 6.67 of 20
    for e in result.events:
        assert set(e) == set(TABLES["events"])
        assert e["kind"] in ("scenario_change", "discovery", "motivation", "curriculum")
    motivations = [e for e in result.events if e["kind"] == "motivation"]
    assert [e["motivation"] for e in motivations] == [r["motivation"] for r in result.epochs]
    names = {g.name for g in sc.goals}
    assert set(result.goal_map.values()) <= names
    for e in result.events:
        if e["kind"] == "discovery" and e["ground_truth"]:
            assert result.goal_map[e["goal"]] == e["ground_truth"]
    # something was found in 20 epochs, and every evaluated agent goal is in the goal map
    assert result.goal_map
    for r in result.evaluation:
        if r["agent_goal"] != -1:
            assert result.goal_map[r["agent_goal"]] == r["goal"]


def _write(tmp: Path, config: ExperimentConfig, result: RunResult) -> Path:
    write_run(tmp, config, result)
    assert {p.name for p in tmp.iterdir()} >= {"config.json", "meta.json"} | {f"{t}.parquet" for t in TABLES}
    return tmp


def test_determinism_byte_identical(tmp_path):
    config = make_config("rldm2025-tabletop", "hgrail", seed=0)
    a = _write(tmp_path / "a", config, short_run("rldm2025-tabletop", "hgrail"))
    b = _write(tmp_path / "b", config, run_experiment(config))
    for table in TABLES:
        assert (a / f"{table}.parquet").read_bytes() == (b / f"{table}.parquet").read_bytes(), table
    assert (a / "config.json").read_bytes() == (b / "config.json").read_bytes()
    # the tables read back as written
    epochs = pq.read_table(a / "epochs.parquet")
    assert epochs.column_names == TABLES["epochs"]
    assert epochs.num_rows == EPOCHS
    other = make_config("rldm2025-tabletop", "hgrail", seed=1)
    c = _write(tmp_path / "c", other, run_experiment(other))
    assert (a / "epochs.parquet").read_bytes() != (c / "epochs.parquet").read_bytes()


def test_evaluation_does_not_change_training():
    base = short_run("icdl2022-reach", "hgrail")
    other = run_experiment(make_config("icdl2022-reach", "hgrail", eval_every=7))
    assert other.epochs == base.epochs
    assert [e for e in other.events if e["kind"] not in ("scenario_change", "curriculum")] == \
        [e for e in base.events if e["kind"] not in ("scenario_change", "curriculum")]


def test_config_is_recorded(tmp_path):
    config = make_config("icdl2022-reach", "rnd-gd")
    out = _write(tmp_path / "run", config, short_run("icdl2022-reach", "rnd-gd"))
    text = (out / "config.json").read_text()
    assert '"system": "rnd-gd"' in text and '"use_motivation_selector": false' in text
    assert dataclasses.asdict(config)["agent"]["use_state_selector"] is False
