"""Issue 14, item 8: inputs a new user tried, each of which gave a traceback or lost work."""

from __future__ import annotations

import json
import re

import pytest

from hgrail.cli import main
from test_cli import VALID, run


def test_report_of_a_phase_without_evaluation(capsys, tmp_path):
    """3 phases in 12 epochs, evaluated every 10: phase 1 (epochs 4-7) holds no evaluation."""
    scenario = tmp_path / "s.toml"
    assert main(["scenario", "generate", "--goals", "6", "--depth", "2", "--changes", "2", "--seed", "1",
                 "--out", str(scenario)]) == 0
    out = tmp_path / "exp"
    code, _, err = run(capsys, "reproduce", "--out", str(out), "--scenario", str(scenario), "--systems",
                       "hgrail,s-gd", "--seeds", "0-0", "--epochs", "12", "--set", "eval_every=10",
                       "--set", "eval_epochs=1", "--jobs", "1")
    assert code == 0, err
    ends = json.loads((out / "report/summary.json").read_text())["systems"]["hgrail"]["phase_end"]
    assert [e["epoch"] for e in ends] == [0, None, 12] and ends[1]["per_seed"] == [None]
    assert "phase 1 (no evaluation)" in (out / "report/summary.md").read_text()


@pytest.mark.parametrize("argv", [["run", "--seed", "-1"], ["run", "--set", "seed=-1"], ["demo", "--seed", "-1"],
                                  ["scenario", "generate", "--goals", "4", "--depth", "2", "--seed", "-1"]])
def test_negative_seed_is_one_line(capsys, tmp_path, argv):
    out = tmp_path / "out"
    code, _, err = run(capsys, *argv, "--out", str(out))
    assert code == 2 and err.count("\n") == 1 and "seed" in err and not out.exists()


@pytest.mark.parametrize("out", ["/proc/x", "/proc/version/x"])
def test_unwritable_out_fails_before_computing(capsys, monkeypatch, out):
    from hgrail.experiment.driver import Run

    monkeypatch.setattr(Run, "step", lambda self: pytest.fail("computed before checking --out"))
    code, _, err = run(capsys, "run", "--epochs", "5", "--out", out)
    assert code == 2 and err.count("\n") == 1 and "cannot write the run folder" in err


def test_summary_columns_with_long_goal_names(capsys, tmp_path):
    scenario = tmp_path / "long.toml"
    scenario.write_text(re.sub(r"\bG(\d)\b", r"goal_number_\1", VALID))
    code, text, _ = run(capsys, "run", "--scenario", str(scenario), "--epochs", "4", "--set", "eval_every=2",
                        "--set", "eval_epochs=1", "--out", str(tmp_path / "run"))
    assert code == 0
    table = text.splitlines()[1:8]
    header = table[0]
    starts = [m.start() for m in re.finditer(r"\S+", header)]  # goal, discovered, score@0, score@4
    assert len(starts) == 4
    for line in table[1:]:
        cells = [m.start() for m in re.finditer(r"\S+", line)]
        assert cells == starts, (header, line)


def test_a_shorter_run_says_where_the_change_moved(capsys, tmp_path):
    code, _, err = run(capsys, "run", "--epochs", "4", "--set", "eval_epochs=1", "--out", str(tmp_path / "run"))
    assert code == 0
    note = "the scenario change moves from epoch 750 to 2"
    assert note in err and err.index(note) < err.index("epoch     4/4")  # said when the run starts


def test_a_goal_too_faint_to_give_is_one_line(capsys, tmp_path):
    out = tmp_path / "run"
    code, _, err = run(capsys, "run", "--scenario", "icdl2022-reach", "--system", "icdl2022", "--epochs", "2",
                       "--set", "agent.goal_discovery.pixel_threshold=250", "--out", str(out))
    assert code == 2 and err.count("\n") == 1 and "pixel_threshold" in err and not out.exists()
