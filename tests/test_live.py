"""Issue 14, items 1-2: the live progress file of a run and ``hgrail watch``."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq

from hgrail.cli import main
from hgrail.experiment.live import LIVE_FILE, read_live
from hgrail.watch import sparkline

SHORT = ["--set", "eval_every=10", "--set", "eval_epochs=1"]


def start(*args: str) -> subprocess.Popen:
    """The real program in the background; its output is not needed."""
    return subprocess.Popen([sys.executable, "-m", "hgrail.cli", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def wait_for(predicate, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.2)


def epoch_lines(path: Path) -> int:
    return path.read_text().count('"kind": "epoch"') if path.exists() else 0


def test_live_file_holds_what_the_tables_hold(capsys, tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--epochs", "25", *SHORT, "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    live = read_live(out / LIVE_FILE)
    assert live.ended and live.start["epochs"] == 25 and live.start["system"] == "hgrail"
    epochs = pq.read_table(out / "epochs.parquet").to_pylist()
    assert len(live.epochs) == len(epochs) == 25
    for line, row in zip(live.epochs, epochs):
        for key in ("epoch", "phase", "motivation", "goal", "success", "trials", "steps"):
            assert line[key] == row[key], key
        assert line["temperature"] == row["temperature"] or (line["temperature"] is None
                                                              and math.isnan(row["temperature"]))
    evaluation = pq.read_table(out / "evaluation.parquet").to_pylist()
    from_table = {(r["epoch"], r["goal"]): r["score"] for r in evaluation}
    from_live = {(e["epoch"], g): s for e in live.evaluations for g, s in e["scores"].items()}
    assert from_live == from_table and [e["epoch"] for e in live.evaluations] == [0, 10, 20, 25]
    assert main(["watch", "--once", str(out)]) == 0
    assert re.match(r"run +epoch +25/25 +goals +\d/6 +competence [\d.]+ [▁-█]{4} .* finished\n",
                    capsys.readouterr().out)


def test_a_killed_run_keeps_every_finished_epoch(tmp_path):
    out = tmp_path / "run"
    proc = start("run", "--epochs", "1000", *SHORT, "--out", str(out), "--quiet")
    try:
        wait_for(lambda: epoch_lines(out / LIVE_FILE) >= 30)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    text = (out / LIVE_FILE).read_text()
    live = read_live(out / LIVE_FILE)
    assert not live.ended and not (out / "epochs.parquet").exists()
    # every line a JSON object; the epochs 0..k without a gap; the last finished epoch is the last line's
    complete = [json.loads(line) for line in text.splitlines(keepends=True) if line.endswith("\n")]
    assert len(complete) == len(text.splitlines()) or not text.endswith("\n")
    k = live.epochs[-1]["epoch"]
    assert k >= 29 and [e["epoch"] for e in live.epochs] == list(range(k + 1))
    assert [e["epoch"] for e in live.evaluations] == list(range(0, k + 1, 10))


def test_a_resumed_run_supersedes_the_lines_it_computes_again(tmp_path):
    path = tmp_path / LIVE_FILE
    line = lambda **r: json.dumps({"time": 1.0, **r}) + "\n"  # noqa: E731
    path.write_text(line(kind="start", epoch=0, epochs=9, goals=["G1"])
                    + "".join(line(kind="epoch", epoch=e, motivation="discovery", found=0) for e in range(5))
                    + line(kind="start", epoch=3, epochs=9, goals=["G1"])  # resumed from the checkpoint of 3
                    + line(kind="epoch", epoch=3, motivation="competence", found=1)
                    + '{"kind": "epoch", "epo')  # a line still being written
    live = read_live(path)
    assert [e["epoch"] for e in live.epochs] == [0, 1, 2, 3] and live.epochs[-1]["found"] == 1


def test_watch_once_shows_a_running_reproduce(tmp_path):
    out = tmp_path / "exp"
    proc = start("reproduce", "--out", str(out), "--systems", "hgrail,s-gd", "--seeds", "0-0", "--epochs", "1000",
                 *SHORT, "--jobs", "1", "--no-report")
    try:
        wait_for(lambda: epoch_lines(out / "runs/hgrail/seed_0" / LIVE_FILE) >= 5)
        watch = subprocess.run([sys.executable, "-m", "hgrail.cli", "watch", "--once", str(out)],
                               capture_output=True, text=True, timeout=60)
    finally:
        proc.send_signal(signal.SIGTERM)  # as Ctrl-C: the experiment stays resumable
        proc.wait(timeout=60)
    assert watch.returncode == 0, watch.stderr
    lines = watch.stdout.splitlines()
    running = re.search(r"^hgrail/seed_0 +epoch +(\d+)/(\d+) .* running$", lines[0])
    assert running, watch.stdout
    assert 0 < int(running[1]) < int(running[2]) == 1000
    assert re.search(r"^s-gd/seed_0 +epoch +0/1000 .* waiting$", lines[1]), watch.stdout
    assert lines[-1] == "0/2 runs finished"


def test_watch_of_a_finished_sweep_and_of_a_wrong_folder(capsys, tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('scenarios = ["rldm2025-tabletop"]\nsystems = ["hgrail"]\nseeds = [0]\nepochs = 12\n'
                     '[set]\neval_every = 10\neval_epochs = 1\n[grid]\n"agent.subgoal_selector.tau_max" = [0.6]\n')
    out = tmp_path / "sweep"
    assert main(["sweep", str(sweep), "--out", str(out), "--jobs", "1", "--no-report"]) == 0
    capsys.readouterr()
    assert main(["watch", str(out)]) == 0  # everything finished: one snapshot, no waiting
    text = capsys.readouterr().out
    assert re.search(r"^rldm2025-tabletop/tau_max=0.6/hgrail/seed_0 +epoch +12/12 +goals +\d/6 .* finished$", text,
                     re.M) and "1/1 runs finished" in text
    assert main(["watch", "--once", str(tmp_path)]) == 2
    assert "not a run, experiment or sweep folder" in capsys.readouterr().err


def test_sparkline():
    assert sparkline([0.0, 0.5, 1.0]) == "▁▅█" and len(sparkline([0.3] * 40)) == 16
