"""``hgrail reproduce`` / ``hgrail resume`` (issue 4): resuming after a kill computes what an uninterrupted
run does, finished runs are never recomputed, the number of workers changes nothing, and bad input is a
one-line error with exit code 2."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from hgrail.cli import main
from hgrail.config import apply_overrides
from hgrail.experiment.checkpoint import save_checkpoint
from hgrail.experiment.driver import Run
from hgrail.experiment.reproduce import Plan, prepare_folder

SCENARIO = "rldm2025-tabletop"
SHORT = ["--set", "eval_every=10", "--set", "eval_epochs=2"]
RUN_FILES = ("config.json", "epochs.parquet", "events.parquet", "evaluation.parquet")


def small(**replace: str) -> list[str]:
    """SMALL with some options replaced, e.g. small(epochs="30")."""
    opts = {"systems": "hgrail,rnd-gd", "seeds": "0-1", "epochs": "20"} | replace
    return [x for k, v in opts.items() for x in (f"--{k}", v)] + SHORT


def hgrail(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    """The real program in a fresh interpreter (its real stderr, its real exit code)."""
    return subprocess.run([sys.executable, "-m", "hgrail.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def cli(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def error_line(err: str) -> str:
    """The one error line of a failed command (other lines of stderr are progress notes)."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.startswith("hgrail: error:")]
    assert len(lines) == 1, err
    assert "\n" not in lines[0]
    return lines[0]


def assert_one_line_exit_2(code: int, err: str) -> str:
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    return error_line(err)


def run_files(out: Path) -> dict[str, bytes]:
    """The bytes of every run's config and tables, keyed by relative path."""
    found = {str(p.relative_to(out)): p.read_bytes() for p in sorted((out / "runs").glob("*/seed_*/*"))
             if p.name in RUN_FILES}
    assert found, f"no run files under {out}"
    return found


def stamps(folder: Path) -> dict[str, tuple[bytes, int]]:
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


def cli_plan() -> Plan:
    """The plan `reproduce --systems hgrail --seeds 0-0 --epochs 20 SHORT` stores."""
    return Plan(SCENARIO, ("hgrail",), (0,), 20, (("eval_every", "10"), ("eval_epochs", "2")))


SMALL = small()  # 2 systems x 2 seeds x 20 epochs


@pytest.fixture(scope="module")
def small_jobs2(tmp_path_factory) -> Path:
    """A finished 2-system x 2-seed experiment, run with two workers."""
    out = tmp_path_factory.mktemp("jobs2") / "exp"
    proc = hgrail("reproduce", "--out", out, *SMALL, "--jobs", 2, "--no-report")
    assert proc.returncode == 0, proc.stderr
    return out


# --- resuming and skipping ------------------------------------------------------------------------
def test_resume_after_kill_equals_uninterrupted_run(tmp_path):
    epochs = 60
    plan = ["--systems", "hgrail", "--seeds", "0-0", "--epochs", epochs, *SHORT]
    a, b = tmp_path / "A", tmp_path / "B"
    checkpoint = a / "runs/hgrail/seed_0/checkpoint.pkl"
    proc = subprocess.Popen([sys.executable, "-m", "hgrail.cli", "reproduce", "--out", str(a), *map(str, plan),
                             "--checkpoint-every", "5", "--jobs", "1", "--no-report"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not checkpoint.exists():
            assert proc.poll() is None, f"the run ended (code {proc.returncode}) before a checkpoint was seen; " \
                                        "make the run longer"
            assert time.monotonic() < deadline, "no checkpoint within 60 s"
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI, its manager and its worker
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert checkpoint.exists(), "the run finished before the kill; make it longer"
    assert not (a / "runs/hgrail/seed_0/meta.json").exists()

    resumed = hgrail("resume", a, "--jobs", 1)
    assert resumed.returncode == 0, resumed.stderr
    assert "0 ran, 1 resumed" in resumed.stderr  # the checkpoint was used, not ignored
    assert not checkpoint.exists()

    fresh = hgrail("reproduce", "--out", b, *plan, "--checkpoint-every", 5, "--jobs", 1, "--no-report")
    assert fresh.returncode == 0, fresh.stderr
    assert run_files(a) == run_files(b)
    assert set(run_files(a)) == {f"runs/hgrail/seed_0/{name}" for name in RUN_FILES}
    assert (a / "experiment.json").read_bytes() == (b / "experiment.json").read_bytes()


def test_finished_runs_are_not_recomputed(small_jobs2):
    before = stamps(small_jobs2)
    again = hgrail("reproduce", "--out", small_jobs2, *SMALL, "--jobs", 2, "--no-report")
    assert again.returncode == 0, again.stderr
    assert "already finished" in again.stderr
    assert "0 ran, 0 resumed, 4 already finished" in again.stderr
    assert stamps(small_jobs2) == before


def test_jobs_do_not_change_results(small_jobs2, tmp_path):
    one = tmp_path / "jobs1"
    proc = hgrail("reproduce", "--out", one, *SMALL, "--jobs", 1, "--no-report")
    assert proc.returncode == 0, proc.stderr
    files = run_files(one)
    assert len(files) == 2 * 2 * len(RUN_FILES)
    assert files == run_files(small_jobs2)


# --- bad input: one line, exit 2, nothing run -------------------------------------------------------
@pytest.mark.parametrize("change", [{"epochs": "30"}, {"systems": "hgrail"}], ids=["epochs", "systems"])
def test_folder_of_another_experiment_is_refused(small_jobs2, change, capsys):
    plan_bytes = (small_jobs2 / "experiment.json").read_bytes()
    code, _, err = cli(capsys, "reproduce", "--out", small_jobs2, *small(**change), "--no-report")
    assert code == 2
    assert "another experiment" in error_line(err)
    assert (small_jobs2 / "experiment.json").read_bytes() == plan_bytes


def test_non_empty_folder_that_is_no_experiment_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine\n")
    code, _, err = cli(capsys, "reproduce", "--out", tmp_path, *SMALL, "--no-report")
    assert code == 2
    assert "not empty" in error_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_corrupt_checkpoint_is_refused_with_its_path(tmp_path):
    out = tmp_path / "exp"
    prepare_folder(out, cli_plan())
    checkpoint = out / "runs/hgrail/seed_0/checkpoint.pkl"
    checkpoint.parent.mkdir(parents=True)
    checkpoint.write_bytes(b"\x80\x05garbage, not a pickle\x00\xff")
    proc = hgrail("resume", out, "--jobs", 1)
    assert proc.returncode == 2, proc.stderr
    line = error_line(proc.stderr)
    assert str(checkpoint) in line and "corrupt" in line
    assert checkpoint.exists()  # left for the user to inspect or delete
    assert not (checkpoint.parent / "meta.json").exists()


def test_checkpoint_of_another_config_is_refused(tmp_path):
    out = tmp_path / "exp"
    plan = cli_plan()
    prepare_folder(out, plan)
    (config,) = plan.configs()
    other = apply_overrides(config, {"eval_epochs": "3"})
    run = Run(other)
    run.step()
    checkpoint = out / "runs/hgrail/seed_0/checkpoint.pkl"
    checkpoint.parent.mkdir(parents=True)
    save_checkpoint(checkpoint, run)
    proc = hgrail("resume", out, "--jobs", 1)
    assert proc.returncode == 2, proc.stderr
    line = error_line(proc.stderr)
    assert str(checkpoint) in line and "another configuration" in line
    assert not (checkpoint.parent / "meta.json").exists()


def test_output_below_a_regular_file_fails_before_running(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    code, _, err = cli(capsys, "reproduce", "--out", blocker / "exp", *SMALL, "--no-report")
    assert code == 2
    assert str(blocker / "exp") in error_line(err)
    assert "runs finished" not in err and " workers;" not in err
    assert blocker.read_text() == "x"


def test_read_only_folder_fails_before_running(tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("running as root: permission bits do not stop root from writing")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        code, _, err = cli(capsys, "reproduce", "--out", folder, *SMALL, "--no-report")
    finally:
        folder.chmod(0o755)
    assert code == 2
    line = error_line(err)
    assert "cannot write" in line and str(folder) in line
    assert "runs finished" not in err and " workers;" not in err
    assert list(folder.iterdir()) == []


@pytest.mark.parametrize(("options", "words"), [
    (small(systems="hgrail,nosuch"), "unknown system"),
    (small(seeds="a-b"), "--seeds 'a-b'"),
    (small(epochs="0"), "--epochs must be positive"),
    ([*SMALL, "--set", "no_such_key=1"], "unknown setting"),
], ids=["system", "seeds", "epochs", "set"])
def test_bad_options_are_one_line_exit_2(tmp_path, capsys, options, words):
    out = tmp_path / "exp"
    code, _, err = cli(capsys, "reproduce", "--out", out, *options, "--no-report")
    line = assert_one_line_exit_2(code, err)
    assert words in line
    assert not out.exists()  # validated before anything is written


# --- the plan ---------------------------------------------------------------------------------------
def test_scaled_phase_schedule(tmp_path):
    out = tmp_path / "exp"
    proc = hgrail("reproduce", "--out", out, "--systems", "hgrail", "--seeds", "0-0", "--epochs", 40, *SHORT,
                  "--jobs", 1, "--no-report")
    assert proc.returncode == 0, proc.stderr
    assert "the scenario change moves from epoch 750 to 20" in proc.stderr
    events = pq.read_table(out / "runs/hgrail/seed_0/events.parquet").to_pylist()
    changes = [(e["epoch"], e["phase"]) for e in events if e["kind"] == "scenario_change"]
    assert changes == [(0, 0), (20, 1)]
    assert json.loads((out / "experiment.json").read_text())["epochs"] == 40
    assert json.loads((out / "runs/hgrail/seed_0/config.json").read_text())["epochs"] == 40
    epochs = pq.read_table(out / "runs/hgrail/seed_0/epochs.parquet").to_pylist()
    assert [r["phase"] for r in epochs] == [0] * 20 + [1] * 20
