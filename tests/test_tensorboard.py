"""Issue 14, item 3: ``--tensorboard`` event files, read back with TensorBoard's own event reader."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from hgrail.cli import main

pytest.importorskip("tensorboardX")
event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")

SHORT = ["--set", "eval_every=10", "--set", "eval_epochs=1"]


def scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar series of the run's event files, as TensorBoard itself reads them."""
    acc = event_accumulator.EventAccumulator(str(folder / "tensorboard"), size_guidance={"scalars": 0})
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_run_events_hold_what_the_tables_hold(capsys, tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--epochs", "30", *SHORT, "--out", str(out), "--tensorboard", "--quiet"]) == 0
    series = scalars(out)
    evaluation = pq.read_table(out / "evaluation.parquet").to_pylist()
    for goal in {r["goal"] for r in evaluation}:
        expected = [(r["epoch"], r["score"]) for r in evaluation if r["goal"] == goal]
        assert series[f"competence/{goal}"] == [(e, pytest.approx(v)) for e, v in expected], goal
    by_epoch: dict[int, list[float]] = {}
    for r in evaluation:
        by_epoch.setdefault(r["epoch"], []).append(r["score"])
    assert series["competence/mean"] == [(e, pytest.approx(sum(v) / len(v))) for e, v in sorted(by_epoch.items())]
    epochs = pq.read_table(out / "epochs.parquet").to_pylist()
    temperature = [(r["epoch"], r["temperature"]) for r in epochs if not math.isnan(r["temperature"])]
    assert series["subgoal_selector/temperature"] == [(e, pytest.approx(v)) for e, v in temperature]
    share = [s for _, s in series["motivation_selector/discovery_share"]]
    assert len(share) == 30 and share[0] == (epochs[0]["motivation"] == "discovery")
    found = [v for _, v in series["goal_discovery/found"]]
    goal_map = json.loads((out / "meta.json").read_text())["goal_map"]
    assert found == sorted(found) and found[-1] == len(set(goal_map.values()))


def test_reproduce_writes_events_per_run_and_identical_tables(capsys, tmp_path):
    common = ["--systems", "hgrail", "--seeds", "0-0", "--epochs", "12", *SHORT, "--jobs", "1", "--no-report"]
    assert main(["reproduce", "--out", str(tmp_path / "a"), *common, "--tensorboard"]) == 0
    assert main(["reproduce", "--out", str(tmp_path / "b"), *common]) == 0
    a, b = tmp_path / "a/runs/hgrail/seed_0", tmp_path / "b/runs/hgrail/seed_0"
    assert scalars(a)["competence/mean"][-1][0] == 12 and not (b / "tensorboard").exists()
    for name in ("epochs", "events", "evaluation"):  # a side output: the results are the same bytes
        assert (a / f"{name}.parquet").read_bytes() == (b / f"{name}.parquet").read_bytes()


def test_without_the_extra_it_is_one_line_and_nothing_written(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "tensorboardX", None)  # as if not installed
    for argv in (["run", "--out", str(tmp_path / "run")], ["reproduce", "--out", str(tmp_path / "exp")]):
        assert main([*argv, "--epochs", "5", "--tensorboard"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "pip install 'hgrail[tensorboard]'" in err
    assert not any(tmp_path.iterdir())
