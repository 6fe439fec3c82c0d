"""The ``hgrail`` command line: scenario commands, the demo, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hgrail.cli import main

ROOT = Path(__file__).resolve().parents[1]
VALID = (ROOT / "src/hgrail/scenarios/builtin/rldm2025-tabletop.toml").read_text()


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_scenario_list_and_show(capsys):
    code, out, _ = run(capsys, "scenario", "list")
    assert code == 0 and "rldm2025-tabletop" in out and "icdl2022-reach" in out
    code, out, _ = run(capsys, "scenario", "show", "rldm2025-tabletop")
    assert code == 0
    assert "G5   <- G4 and G3" in out and "G6   absent" in out and "exclusive: G5 / G6" in out


def test_scenario_check_ok(capsys, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(VALID)
    code, out, _ = run(capsys, "scenario", "check", str(path))
    assert code == 0 and "ok (7 objects, 6 goals, 2 phases)" in out


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace('name = "G1"', 'name = "G1"\ncolour = 1', 1), "goal[0].colour"),
    (lambda t: t.replace('G3 = "G1"', 'G3 = "G1 and"'), "phase[0].requires.G3"),
    (lambda t: t.replace('G3 = "G1"', 'G3 = "G9"'), "phase[0].requires.G3"),
    (lambda t: t.replace("epochs = 1500", "epochs = 0"), "epochs"),
    (lambda t: t.replace("start_epoch = 750", "start_epoch = 2000"), "phase[1].start_epoch"),
    (lambda t: t.replace("[[object]]", "[[object]", 1), "TOML"),
    (lambda t: t.replace("position = [0.25, 0.40]", "position = [0.95, 0.40]"), "object 'blue_button'.position"),
    (lambda t: t.replace('G3 = "G1"', 'G3 = "G1"\nG1 = "G3"'), "goal 'G1'"),
])
def test_scenario_check_errors_are_one_line_exit_2(capsys, tmp_path, edit, key):
    path = tmp_path / "bad.toml"
    path.write_text(edit(VALID))
    code, out, err = run(capsys, "scenario", "check", str(path))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(path) in err and key in err and "Traceback" not in err


def test_unknown_subcommand_and_option(capsys):
    assert run(capsys, "bogus")[0] == 2
    code, _, err = run(capsys, "demo", "--bogus")
    assert code == 2 and err.count("\n") == 1


def test_demo_writes_frames_and_refuses_to_overwrite(capsys, tmp_path):
    out_dir = tmp_path / "demo"
    code, out, _ = run(capsys, "demo", "--epochs", "3", "--out", str(out_dir))
    assert code == 0 and "saved" in out
    pngs = sorted(out_dir.glob("*.png"))
    assert pngs and pngs[-1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = {p: p.stat().st_mtime_ns for p in pngs}
    code, _, err = run(capsys, "demo", "--epochs", "3", "--out", str(out_dir))
    assert code == 2 and "--overwrite" in err
    assert {p: p.stat().st_mtime_ns for p in pngs} == before


def test_demo_bad_budget(capsys, tmp_path):
    code, _, err = run(capsys, "demo", "--epochs", "0", "--out", str(tmp_path / "x"))
    assert code == 2 and "--epochs" in err


def test_console_script_runs_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hgrail.cli", "scenario", "check", str(tmp_path / "none.toml")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "none.toml" in proc.stderr


def test_docs_example_is_a_valid_scenario():
    from hgrail.scenarios.schema import parse_scenario

    text = (ROOT / "docs/scenarios.md").read_text()
    example = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    scenario = parse_scenario(example, "docs/scenarios.md")
    assert [g.name for g in scenario.goals] == ["G1", "G2", "G3"] and len(scenario.phases) == 2


@pytest.mark.parametrize("argv, needle", [
    (["--system", "foo"], "unknown system"),
    (["--set", "agent.bogus=1"], "unknown setting 'bogus'"),
    (["--set", "agent.max_trial_steps=abc"], "expected a int value"),
    (["--set", "agent.experts"], "expected KEY=VALUE"),
    (["--epochs", "0"], "--epochs must be positive"),
    (["--scenario", "nowhere.toml"], "no such scenario"),
])
def test_run_bad_input_is_one_line_exit_2(capsys, tmp_path, argv, needle):
    out = tmp_path / "run"
    code, _, err = run(capsys, "run", "--out", str(out), *argv)
    assert code == 2 and err.count("\n") == 1 and needle in err and not out.exists()


def test_compare_reference_bad_override_is_one_line_exit_2(capsys, tmp_path):
    out = tmp_path / "cmp"
    code, _, err = run(capsys, "compare-reference", "--out", str(out), "--set", "agent.bogus=1")
    assert code == 2 and err.count("\n") == 1 and "unknown setting 'bogus'" in err and not out.exists()


def test_run_writes_the_run_folder_and_refuses_to_overwrite(capsys, tmp_path):
    out = tmp_path / "run"
    code, text, _ = run(capsys, "run", "--epochs", "10", "--set", "eval_every=5", "--set", "eval_epochs=1",
                        "--out", str(out))
    assert code == 0 and "discovered" in text and "mean" in text
    names = {"config.json", "meta.json", "epochs.parquet", "events.parquet", "evaluation.parquet"}
    assert names <= {p.name for p in out.iterdir()}
    before = (out / "epochs.parquet").read_bytes()
    code, _, err = run(capsys, "run", "--epochs", "5", "--out", str(out))
    assert code == 2 and "--overwrite" in err and (out / "epochs.parquet").read_bytes() == before


@pytest.mark.parametrize("model, note", [("auto", "the experts plan with the env's own forward model"),
                                         ("learned", "--set agent.world_model=exact"), ("exact", None)])
def test_the_world_model_on_the_plane_gets_a_note(capsys, tmp_path, model, note):
    """Reach2D does not perceive the heading: `run` says which model plans, and how to use the env's own."""
    code, _, err = run(capsys, "run", "--scenario", "icdl2022-reach", "--epochs", "1", "--quiet", "--out",
                       str(tmp_path / "r"), "--set", f"agent.world_model={model}")
    assert code == 0 and ("does not perceive the heading" in err) == (note is not None)
    assert note is None or note in err
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["world_model"] == ("learned" if model == "learned" else "exact")  # what planned, in the folder
