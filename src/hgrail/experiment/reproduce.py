"""The paper's protocol in one command (SPEC §7): systems x seeds in parallel worker processes, each run
checkpointed, an interrupted experiment resumed where it stopped.

Layout of an experiment folder::

    DIR/experiment.json                  what the experiment is (scenario, systems, seeds, epochs, overrides)
    DIR/runs/<system>/seed_<k>/          one run folder each (SPEC §7); meta.json is written last
    DIR/runs/<system>/seed_<k>/checkpoint.pkl   while the run is unfinished
    DIR/report/                          written by ``hgrail report``

The backend (:mod:`~hgrail.experiment.backends`) only schedules runs: what a run computes depends neither on
it nor on the number of workers.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import __version__
from ..config import ExperimentConfig, apply_overrides, system_config
from .checkpoint import load_checkpoint, save_checkpoint
from .driver import Run, RunObserver, run_to_end
from .live import LIVE_FILE, LiveLog
from .storage import make_writable_folder, write_run

if TYPE_CHECKING:  # backends imports this module
    from .backends import Backend, Task

__all__ = ["Plan", "ExperimentError", "claim_folder", "prepare_folder", "run_plan", "run_tasks", "run_folder",
           "execute", "execute_with_tensorboard"]

PLAN_FILE = "experiment.json"


class ExperimentError(RuntimeError):
    """An experiment folder or plan that cannot be used (one-line message)."""


@dataclass(frozen=True)
class Plan:
    """What an experiment is: everything that decides its results."""

    scenario: str = "rldm2025-tabletop"
    systems: tuple[str, ...] = ("hgrail", "s-gd", "rnd-gd")
    seeds: tuple[int, ...] = tuple(range(10))
    epochs: int = 0  #: 0: the scenario's
    overrides: tuple[tuple[str, str], ...] = ()

    def configs(self) -> list[ExperimentConfig]:
        """One configuration per (system, seed), in a fixed order."""
        out = []
        for system in self.systems:
            for seed in self.seeds:
                base = ExperimentConfig(scenario=self.scenario, system=system, seed=seed, epochs=self.epochs,
                                        agent=system_config(system))
                out.append(apply_overrides(base, dict(self.overrides)))
        return out

    def to_json(self) -> str:
        return json.dumps({"hgrail": __version__, **asdict(self)}, indent=2, sort_keys=True)


def run_folder(out: Path, config: ExperimentConfig) -> Path:
    """Where the run of ``config`` lives inside experiment folder ``out``."""
    return out / "runs" / config.system / f"seed_{config.seed}"


def claim_folder(out: Path, marker: str, text: str, what: str) -> None:
    """Create ``out`` with its ``marker`` file holding ``text``, or check that it holds that very text;
    fail early, in one line, if the folder is someone else's or not writable."""
    path = out / marker
    try:
        if path.exists():
            try:
                same = json.loads(path.read_text()) == json.loads(text)
            except ValueError:
                same = False
            if not same:
                raise ExperimentError(f"{out} holds another {what} ({path} differs); choose another --out, "
                                      f"or `hgrail resume {out}` to continue that one")
        elif out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise ExperimentError(f"{out} is not empty (or not a folder) and is not an hgrail {what}; "
                                  "choose another --out")
        make_writable_folder(out)
        if not path.exists():
            path.write_text(text + "\n")
    except OSError as err:
        raise ExperimentError(f"cannot write to {out} ({err.strerror}); choose another --out") from None


def prepare_folder(out: Path, plan: Plan) -> None:
    """Create the experiment folder ``out`` or check that it holds this very experiment."""
    claim_folder(out, PLAN_FILE, plan.to_json(), "experiment")


def load_plan(out: Path) -> Plan:
    """The plan stored in an experiment folder (for ``hgrail resume``)."""
    plan_file = out / PLAN_FILE
    try:
        raw = json.loads(plan_file.read_text())
        raw.pop("hgrail", None)
        return Plan(raw["scenario"], tuple(raw["systems"]), tuple(raw["seeds"]), raw["epochs"],
                    tuple(tuple(kv) for kv in raw["overrides"]))
    except (OSError, ValueError, KeyError, TypeError):
        raise ExperimentError(f"{plan_file}: missing or unreadable; is {out} an hgrail experiment folder?") from None


def is_finished(folder: Path, config: ExperimentConfig) -> bool:
    """A run is finished when its meta.json (written last) exists beside its own config."""
    try:
        return (folder / "meta.json").exists() and (folder / "config.json").read_text() == config.to_json() + "\n"
    except OSError:
        return False


def execute(config: ExperimentConfig, folder: Path, checkpoint_every: int, progress: Any = None,
            key: Any = None, tensorboard: bool = False, robot: str | None = None) -> str:
    """Run (or resume) one run to its end; the body of a worker process.

    ``progress`` (a queue) receives ``(key, Run.progress())`` at most twice a second. The run's live file
    (:mod:`~hgrail.experiment.live`) gets a line per epoch and per evaluation as they happen, and with
    ``tensorboard`` its folder gets TensorBoard event files. With a ``robot`` file the run drives that
    cell; a safety stop leaves the last checkpoint as it is and propagates.
    """
    if is_finished(folder, config):
        return "skipped"
    folder.mkdir(parents=True, exist_ok=True)
    checkpoint = folder / "checkpoint.pkl"
    run = load_checkpoint(checkpoint, config) if checkpoint.exists() else Run(config, robot)
    try:
        return _advance(run, folder, checkpoint, checkpoint_every, progress, key, tensorboard)
    finally:
        if robot is not None:
            run.env.close()


def _advance(run: Run, folder: Path, checkpoint: Path, checkpoint_every: int, progress: Any, key: Any,
             tensorboard: bool) -> str:
    config = run.config
    resumed = run.epoch > 0
    observers: list[RunObserver] = [LiveLog(folder / LIVE_FILE, run), _Checkpoints(checkpoint, checkpoint_every)]
    if tensorboard:
        from .tensorboard import TensorBoardLog

        observers.append(TensorBoardLog(folder, run))
    if progress is not None:  # at once: the backend learns that this run has started
        progress.put((key, run.progress()))
        observers.append(_Progress(progress, key))
    run_to_end(run, observers=observers)
    write_run(folder, config, run.result, run.scenario.text)
    checkpoint.unlink(missing_ok=True)
    return "resumed" if resumed else "ran"


def execute_with_tensorboard(config: ExperimentConfig, folder: Path, checkpoint_every: int, progress: Any = None,
                             key: Any = None) -> str:
    """:func:`execute` with TensorBoard event files: a plain function, as Ray's tasks must be."""
    return execute(config, folder, checkpoint_every, progress, key, tensorboard=True)


class _Checkpoints:
    """Save the run every ``every`` epochs (not at its end: the run folder is written then)."""

    def __init__(self, path: Path, every: int) -> None:
        self.path, self.every = path, every

    def observe(self, run: Run) -> None:
        if run.epoch % self.every == 0 and not run.done:
            save_checkpoint(self.path, run)

    def close(self, run: Run) -> None:
        pass


class _Progress:
    """Send ``(key, run.progress())`` to the backend's queue at most twice a second."""

    def __init__(self, queue: Any, key: Any) -> None:
        self.queue, self.key, self.last_sent = queue, key, time.monotonic()

    def observe(self, run: Run) -> None:
        if time.monotonic() - self.last_sent > 0.5:
            self.last_sent = time.monotonic()
            self.queue.put((self.key, run.progress()))

    def close(self, run: Run) -> None:
        pass


def run_tasks(tasks: list[Task], backend: Backend, checkpoint_every: int = 50,
              labels: list[str] | None = None) -> list[str]:
    """Run every unfinished task on ``backend`` with a live display; return each task's status."""
    labels = labels or [f"{c.system} seed {c.seed}" for c, _ in tasks]
    status = ["skipped" if is_finished(folder, c) else "" for c, folder in tasks]
    todo = [k for k, s in enumerate(status) if not s]
    display = _Display(len(tasks), len(tasks) - len(todo))

    def done(k: int, s: str) -> None:
        status[todo[k]] = s
        display.finished(todo[k])

    backend.run([tasks[k] for k in todo], checkpoint_every,
                lambda k, p: display.update(todo[k], labels[todo[k]], p), done)
    display.close()
    return status


def run_plan(out: Path, plan: Plan, backend: Backend, checkpoint_every: int = 50) -> dict[str, str]:
    """Run every unfinished run of ``plan``; return each run's status by ``system/seed_k``."""
    configs = plan.configs()
    status = run_tasks([(c, run_folder(out, c)) for c in configs], backend, checkpoint_every)
    return {f"{c.system}/seed_{c.seed}": s for c, s in zip(configs, status)}


class _Display:
    """One line per running run and the overall progress: live on a terminal, a plain log otherwise."""

    def __init__(self, n_runs: int, n_done: int) -> None:
        self.n_runs, self.n_done = n_runs, n_done
        self.running: dict[int, tuple[str, dict[str, Any]]] = {}
        self.ended: set[int] = set()  # late progress messages of finished runs are ignored
        self.t0, self.last_log = time.monotonic(), 0.0
        self.live = None
        if sys.stderr.isatty():
            try:
                from rich.console import Console
                from rich.live import Live

                self.live = Live(console=Console(stderr=True), refresh_per_second=4, transient=True)
                self.live.start()
            except ImportError:
                self.live = None

    def update(self, key: int, label: str, p: dict[str, Any]) -> None:
        if key in self.ended:
            return
        self.running[key] = (label, p)
        self._show()

    def finished(self, key: int) -> None:
        self.running.pop(key, None)
        self.ended.add(key)
        self.n_done += 1
        self._show(force=True)

    def _fraction(self) -> float:
        partial = sum(p["epoch"] / max(p["epochs"], 1) for _, p in self.running.values())
        return (self.n_done + partial) / max(self.n_runs, 1)

    def _eta(self) -> str:
        frac, elapsed = self._fraction(), time.monotonic() - self.t0
        if frac < 0.02:  # too early: start-up (a Ray cluster, say) would dominate the estimate
            return "?"
        left = elapsed * (1 - frac) / frac
        return f"{int(left // 60)}m{int(left % 60):02d}s"

    def _lines(self) -> list[str]:
        lines = [f"{label:<16} epoch {p['epoch']:5d}/{p['epochs']:<5} goals {p['goals']:2d}  "
                 f"competence {p['competence']:.2f}" for _, (label, p) in sorted(self.running.items())]
        lines.append(f"runs finished {self.n_done}/{self.n_runs}  overall {100 * self._fraction():5.1f}%  "
                     f"time left ~{self._eta()}")
        return lines

    def _show(self, force: bool = False) -> None:
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text("\n".join(self._lines())))
        elif force or time.monotonic() - self.last_log > 30:
            self.last_log = time.monotonic()
            print(self._lines()[-1], file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()
        print(f"runs finished {self.n_done}/{self.n_runs} in {time.monotonic() - self.t0:.0f} s", file=sys.stderr)


def default_jobs() -> int:
    """One worker per usable core."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
