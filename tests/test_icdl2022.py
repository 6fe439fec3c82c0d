"""The icdl2022 preset (goals given, exact forward model) and the comparison with the authors' code."""

from __future__ import annotations

import pickle

import numpy as np
from PIL import Image

from hgrail.cli import main
from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.envs import label_horizon, make_env, world_model_kind
from hgrail.envs.reach2d_v0 import Reach2DEnv
from hgrail.envs.tabletop_v0 import TabletopEnv
from hgrail.experiment.driver import Run
from hgrail.experiment.given import EnvForwardModel
from hgrail.report.compare import load_reference


def short(system: str = "icdl2022", **kw) -> ExperimentConfig:
    return ExperimentConfig(scenario="icdl2022-reach", system=system, epochs=30, eval_every=10, eval_epochs=2,
                            agent=system_config(system), **kw)


def test_preset_switches():
    agent = system_config("icdl2022")
    assert not agent.use_motivation_selector and not agent.use_state_selector
    assert agent.goals == "given" and agent.world_model == "exact"


def test_preset_runs_with_given_goals_and_the_exact_model():
    run = Run(short())
    assert isinstance(run.agent.world_model, EnvForwardModel)
    assert run.result.goal_map == {i: f"G{i + 1}" for i in range(6)}
    while not run.done:
        run.step()
    assert len(run.agent.grm) == 6  # nothing discovered beyond the six given goals
    assert {r["motivation"] for r in run.result.epochs} == {"competence"}
    given = [e for e in run.result.events if e["kind"] == "discovery"]
    assert [e["detail"] for e in given] == ["given"] * 6 and {e["epoch"] for e in given} == {0}
    assert max(r["score"] for r in run.result.evaluation) > 0  # it learns something in 30 epochs


def test_auto_plans_with_the_exact_model_only_where_the_perception_hides_the_move():
    """The plane hides the heading: auto is its exact model; the tabletop perceives its moves: learned."""
    class HidesWithoutModel:
        hidden_state = "a wheel's angle"

    assert system_config("hgrail").world_model == "auto"
    assert world_model_kind("auto", Reach2DEnv) == "exact" and world_model_kind("auto", TabletopEnv) == "learned"
    assert world_model_kind("auto", HidesWithoutModel) == "learned"  # nothing better to plan with
    assert world_model_kind("learned", Reach2DEnv) == "learned" and world_model_kind("exact", TabletopEnv) == "exact"
    assert isinstance(Run(short("hgrail")).agent.world_model, EnvForwardModel)
    tabletop = ExperimentConfig(scenario="rldm2025-tabletop", system="hgrail", agent=system_config("hgrail"))
    assert not isinstance(Run(tabletop).agent.world_model, EnvForwardModel)


def test_the_plane_labels_as_far_back_as_its_trips_unless_told():
    """trace_length 0 (the default) is the env's label_horizon: 30 on the plane, the authors' 15 elsewhere;
    a value given, and hgrail-authors' 15, stay as they are."""
    def horizon(system: str, scenario: str = "icdl2022-reach", **overrides) -> int:
        agent = apply_overrides(system_config(system), overrides)
        return Run(ExperimentConfig(scenario=scenario, system=system, agent=agent)).agent.config.experts.trace_length

    assert system_config("hgrail").experts.trace_length == 0
    assert horizon("hgrail") == 30 and horizon("hgrail", "rldm2025-tabletop") == 15
    assert horizon("hgrail-authors") == 15 and horizon("hgrail", **{"experts.trace_length": 12}) == 12
    assert label_horizon(0, TabletopEnv) == 0 and label_horizon(0, Reach2DEnv) == 30 == label_horizon(30, Reach2DEnv)


def test_exact_model_predicts_the_next_perception():
    run = Run(short())
    env = run.env.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(50):
        actions = rng.uniform(-1, 1, (20, 1))
        predicted = run.agent.world_model.predict(None, actions)
        state = env.get_state()
        obs = env.step(actions[3].astype(np.float32))[0]
        np.testing.assert_allclose(obs["perception"][:6], predicted[3][:6], atol=1e-12)
        env.set_state(state)
        env.step(actions[0].astype(np.float32))


def test_checkpoint_round_trip_rebinds_the_exact_model():
    a, b = Run(short()), Run(short())
    for _ in range(12):
        a.step()
        b.step()
    b = pickle.loads(pickle.dumps(b))
    assert b.agent.world_model._predict.__self__ is b.env.unwrapped
    while not a.done:
        a.step()
    while not b.done:
        b.step()
    assert a.result.epochs == b.result.epochs and a.result.evaluation == b.result.evaluation


def test_tabletop_exact_model_predicts_the_next_perception():
    """The twin's exact model (used by hgrail-oracle-skills and agent.world_model=exact) is its own step."""
    env = make_env("rldm2025-tabletop").unwrapped
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(60):
        actions = rng.uniform(-1, 1, (5, 3))
        predicted = env.predict_perception(actions)
        obs, *_, info = env.step(actions[2].astype(np.float32))
        if not info["events"]:  # object states are predicted unchanged
            np.testing.assert_allclose(predicted[2], obs["perception"], atol=1e-6)


def test_reference_csv():
    ref = load_reference()
    assert sorted(ref) == [1, 2, 3]
    assert ref[1][0]["G1"] == 3 and ref[1][0]["G4"] == 0
    assert max(ref[1]) == 1600 and max(ref[2]) == 1350 and max(ref[3]) == 1100
    assert all(set(goals) == {f"G{i}" for i in range(1, 7)} for seed in ref.values() for goals in seed.values())


def test_comparison_report_renders(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare-reference", "--out", str(out), "--seeds", "1", "--epochs", "40", "--jobs", "1"])
    assert code == 0, capsys.readouterr().err
    text = (out / "comparison" / "icdl2022.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| G")]
    assert len(rows) == 6 and "authors' code" in text and "hgrail --system icdl2022" in text
    Image.open(out / "comparison" / "icdl2022.png").verify()
