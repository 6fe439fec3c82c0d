"""``hgrail sweep``: the sweep file's validation, the local and Ray backends, retries, the report."""

from __future__ import annotations

import json
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hgrail.cli import main
from hgrail.experiment.backends import LocalBackend, RayBackend, import_ray
from hgrail.experiment.reproduce import run_tasks
from hgrail.experiment.sweep import SweepError, load_sweep, parse_sweep, prepare_sweep, sweep_tasks
from hgrail.scenarios import load_scenario

SWEEP = """
scenarios = ["rldm2025-tabletop"]
systems = ["hgrail", "s-gd"]
seeds = [0]
epochs = 30
[grid]
"agent.subgoal_selector.tau_max" = [0.6, 0.2]
"""
RESULT_FILES = ("config.json", "epochs.parquet", "events.parquet", "evaluation.parquet")


def hgrail(*args) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("hgrail")
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, timeout=600)


def results(folder: Path) -> dict[str, bytes]:
    """Every run's result files (not the wall-time meta.json) by path relative to the sweep folder."""
    return {str(p.relative_to(folder)): p.read_bytes() for name in RESULT_FILES for p in folder.rglob(name)}


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- the sweep file -----------------------------------------------------------------------------
def test_cells_cover_the_grid_and_are_named_by_it(tmp_path):
    sweep = parse_sweep(SWEEP.replace("[grid]", '[set]\n"agent.experts.anti_trace_patience" = 3\n[grid]'),
                        tmp_path / "s.toml")
    cells = sweep.cells()
    assert [c.name for c in cells] == ["rldm2025-tabletop/tau_max=0.6", "rldm2025-tabletop/tau_max=0.2"]
    configs = cells[1].plan.configs()
    assert [c.system for c in configs] == ["hgrail", "s-gd"]
    assert all(c.agent.subgoal_selector.tau_max == 0.2 and c.agent.experts.anti_trace_patience == 3
               for c in configs)
    assert all(c.epochs == 30 for c in configs)


def test_no_grid_gives_one_default_cell_and_scenario_paths_are_relative_to_the_file(tmp_path):
    (tmp_path / "scen").mkdir()
    assert main(["scenario", "generate", "--goals", "4", "--depth", "2", "--seed", "3",
                 "--out", str(tmp_path / "scen/gen.toml")]) == 0
    sweep = parse_sweep('scenarios = ["scen/gen.toml", "rldm2025-tabletop"]\nsystems = ["hgrail"]\nseeds = "0-2"\n',
                        tmp_path / "s.toml")
    assert sweep.seeds == (0, 1, 2)
    assert sweep.scenarios[0] == str((tmp_path / "scen/gen.toml").resolve())
    assert [c.name.split("/")[1] for c in sweep.cells()] == ["default", "default"]


@pytest.mark.parametrize("text, message", [
    ("colour = 3\n" + SWEEP, "colour: unknown key"),
    (SWEEP.replace('"agent.subgoal_selector.tau_max" = [0.6, 0.2]', ""), "[grid]: is empty"),
    (SWEEP.replace("[0.6, 0.2]", "[]"), "grid.agent.subgoal_selector.tau_max: needs a non-empty list"),
    (SWEEP.replace("tau_max", "tau_maximum"), "unknown setting 'tau_maximum'"),
    (SWEEP.replace("[0.6, 0.2]", '["hot", 0.2]'), "expected a float value"),
    (SWEEP.replace('"s-gd"', '"sgd"'), "systems: unknown system 'sgd'"),
    (SWEEP.replace("seeds = [0]", "seeds = []"), "seeds: must be a non-empty list"),
    (SWEEP.replace("seeds = [0]", 'seeds = "9-2"'), "seeds: '9-2' is not a range"),
    (SWEEP.replace("epochs = 30", "epochs = 0"), "epochs: must be a positive integer"),
    (SWEEP.replace('scenarios = ["rldm2025-tabletop"]', 'scenarios = ["nowhere"]'), "scenarios:"),
    (SWEEP.replace('scenarios = ["rldm2025-tabletop"]\n', ""), "scenarios: missing"),
    (SWEEP.replace("epochs = 30", "epochs = "), "not valid TOML"),
    (SWEEP.replace("[grid]", '[set]\nsystem = "s-gd"\n[grid]'), "system: is set by the top-level keys"),
    (SWEEP + "seed = [5, 6]\n", "seed: is set by the top-level keys"),
    (SWEEP.replace("[grid]", '[set]\n"agent.subgoal_selector.tau_max" = 0.3\n[grid]'), "is in both [set] and [grid]"),
    (SWEEP.replace("[0.6, 0.2]", "[0.6, 0.60]"), "lists a value twice"),
    (SWEEP.replace("[0.6, 0.2]", "[1, 1.0]"), "are the same runs"),
    (SWEEP.replace('["rldm2025-tabletop"]', '["rldm2025-tabletop", "rldm2025-tabletop"]'), "lists a value twice"),
    (SWEEP.replace("seeds = [0]", 'seeds = "0-100000000"'), "more than 100000 seeds"),
])
def test_bad_sweep_files_are_one_line_errors_and_write_nothing(tmp_path, capsys, text, message):
    path = write(tmp_path, text)
    with pytest.raises(SweepError, match=re.escape(message)):
        load_sweep(path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "Traceback" not in err
    assert not out.exists()


def test_nested_tables_are_dotted_keys_and_names_cannot_leave_the_folder(tmp_path):
    nested = SWEEP.replace('[grid]\n"agent.subgoal_selector.tau_max" = [0.6, 0.2]',
                           "[grid.agent.subgoal_selector]\ntau_max = [0.6, 0.2]")
    assert parse_sweep(nested, tmp_path / "s.toml") == parse_sweep(SWEEP, tmp_path / "s.toml")
    text = load_scenario("rldm2025-tabletop").text.replace('name = "rldm2025-tabletop"', 'name = "../../report"')
    (tmp_path / "odd.toml").write_text(text)
    sweep = parse_sweep('scenarios = ["odd.toml"]\nsystems = ["hgrail"]\nseeds = [0]\n', tmp_path / "s.toml")
    (cell,) = prepare_sweep(tmp_path / "out", sweep)
    assert cell.name == "_.._.._report/default" and (tmp_path / "out" / cell.name / "experiment.json").exists()
    with pytest.raises(SweepError, match="lists one scenario twice"):
        parse_sweep('scenarios = ["odd.toml", "./odd.toml"]\nsystems = ["hgrail"]\nseeds = [0]\n',
                    tmp_path / "s.toml")


def test_an_out_that_is_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "afile").write_text("keep me")
    assert main(["sweep", str(write(tmp_path, SWEEP)), "--out", str(tmp_path / "afile")]) == 2
    assert "is not empty (or not a folder)" in capsys.readouterr().err
    assert (tmp_path / "afile").read_text() == "keep me"


def test_a_folder_of_another_sweep_is_refused(tmp_path, capsys):
    prepare_sweep(tmp_path / "out", parse_sweep(SWEEP, tmp_path / "s.toml"))
    other = write(tmp_path, SWEEP.replace("epochs = 30", "epochs = 31"))
    assert main(["sweep", str(other), "--out", str(tmp_path / "out")]) == 2
    assert "holds another sweep" in capsys.readouterr().err


def test_ray_backend_without_ray_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(RuntimeError, match=r"pip install 'hgrail\[ray\]'"):
        RayBackend(1).run([], 10, lambda *a: None, lambda *a: None)


# --- running --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> Path:
    """The sweep run on the local backend with 2 workers, then reported."""
    base = tmp_path_factory.mktemp("local")
    done = hgrail("sweep", write(base, SWEEP), "--out", base / "out", "--jobs", 2, "--checkpoint-every", 5)
    assert done.returncode == 0, done.stderr
    return base / "out"


@pytest.mark.slow
def test_local_sweep_writes_every_cell_and_a_report_grouped_by_parameter(local_sweep):
    assert len(results(local_sweep)) == 4 * len(RESULT_FILES)
    for cell in ("tau_max=0.6", "tau_max=0.2"):
        assert (local_sweep / "rldm2025-tabletop" / cell / "report" / "summary.json").exists()
    summary = json.loads((local_sweep / "report" / "summary.json").read_text())
    assert [c["params"] for c in summary["cells"]] == [{"agent.subgoal_selector.tau_max": v} for v in ("0.6", "0.2")]
    by = summary["by_parameter"]["agent.subgoal_selector.tau_max"]
    for cell in summary["cells"]:  # one cell per value here, so the marginal is that cell's own number
        value = cell["params"]["agent.subgoal_selector.tau_max"]
        cell_summary = json.loads((local_sweep / cell["cell"] / "report" / "summary.json").read_text())
        for system, row in cell["systems"].items():
            final = cell_summary["systems"][system]["phase_end"][-1]["mean"]
            assert row["phase_end"][-1] == final and by[value][system] == {"mean": pytest.approx(final), "cells": 1}
    assert (local_sweep / "report" / "sweep_competence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Effect of agent.subgoal_selector.tau_max" in (local_sweep / "report" / "summary.md").read_text()


@pytest.mark.slow
def test_rerunning_a_finished_sweep_recomputes_nothing(local_sweep, tmp_path):
    before = results(local_sweep)
    again = hgrail("resume", local_sweep, "--jobs", 2)
    assert again.returncode == 0, again.stderr
    assert "0 ran, 0 resumed, 4 already finished" in again.stderr
    assert results(local_sweep) == before


@pytest.mark.slow
def test_a_lost_local_worker_is_retried_from_its_checkpoint(local_sweep, tmp_path):
    import faults

    cells = prepare_sweep(tmp_path / "out", parse_sweep(SWEEP, tmp_path / "s.toml"))
    tasks, labels = sweep_tasks(tmp_path / "out", cells)
    # One worker for four runs: each death breaks the pool, but only the run that was running is charged.
    status = run_tasks(tasks, LocalBackend(1, retries=1, task=faults.killed_once), 5, labels)
    assert status == ["resumed"] * 4  # each died once after its epoch-10 checkpoint, then resumed
    assert results(tmp_path / "out") == results(local_sweep)


@pytest.mark.slow
def test_ray_backend_equals_local_and_retries_a_killed_worker(local_sweep, tmp_path):
    try:  # before any other import of Ray: it sets up the private cluster's environment
        ray = import_ray()
    except RuntimeError:
        pytest.skip("Ray is not installed (the dev extra installs it)")

    out = tmp_path / "out"
    cells = prepare_sweep(out, parse_sweep(SWEEP, tmp_path / "s.toml"))
    tasks, labels = sweep_tasks(out, cells)
    ray.cloudpickle.register_pickle_by_value(__import__("faults"))  # Ray workers do not see tests/
    try:
        import faults

        status = run_tasks(tasks, RayBackend(2, task=faults.killed_once), 5, labels)
    finally:
        if ray.is_initialized():
            ray.shutdown()
    assert status == ["resumed"] * 4  # every worker was killed once, and Ray retried it from its checkpoint
    assert results(out) == results(local_sweep)
    shutil.rmtree(out)


def test_the_documented_example_sweep_is_valid():
    path = Path(__file__).parents[1] / "docs" / "examples" / "tau-sweep.toml"
    sweep = load_sweep(path)
    assert len(sweep.cells()) == 2 and sweep.seeds == (0, 1, 2)


def _status(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text()
    except OSError:  # gone meanwhile
        return "zombie"


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        out |= {int(c) for c in (task / "children").read_text().split()}
    return out


@pytest.mark.slow
def test_sigterm_stops_the_workers_at_once_and_the_sweep_resumes(tmp_path):
    path = write(tmp_path, SWEEP.replace("epochs = 30", "epochs = 200").replace(', "s-gd"', ""))
    out = tmp_path / "out"
    cmd = [str(Path(sys.executable).with_name("hgrail")), "sweep", str(path), "--out", str(out), "--jobs", "2",
           "--checkpoint-every", "5", "--no-report"]
    with subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True) as proc:
        try:
            deadline = time.monotonic() + 120
            while not list(out.rglob("checkpoint.pkl")):
                assert proc.poll() is None and time.monotonic() < deadline, "no checkpoint before the end"
                time.sleep(0.05)
            workers = _children(proc.pid)
            proc.send_signal(signal.SIGTERM)  # to the driver only, as a batch scheduler may
            assert proc.wait(timeout=30) == 130
        finally:
            if proc.poll() is None:
                proc.kill()
        assert f"resume with: hgrail resume {out}" in proc.stderr.read()
    time.sleep(0.5)
    alive = [p for p in workers if Path(f"/proc/{p}").exists() and "zombie" not in _status(p)]
    assert not alive, "workers outlived the driver"
    resumed = hgrail("resume", out, "--jobs", 2)
    assert resumed.returncode == 0, resumed.stderr
    assert re.search(r"runs: [01] ran, [12] resumed, 0 already finished", resumed.stderr)  # checkpoints used
