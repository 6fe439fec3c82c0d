"""The paper's protocol in one command (SPEC §7): systems x seeds in parallel worker processes, each run
checkpointed, an interrupted experiment resumed where it stopped.

An experiment folder holds its plan (``experiment.json``) and one run folder per system and seed
(:mod:`~hgrail.experiment.layout`). The backend (:mod:`~hgrail.experiment.backends`) only schedules runs,
each one :func:`~hgrail.experiment.worker.execute`: what a run computes depends neither on the backend nor
on the number of workers.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..config import ExperimentConfig, apply_overrides, system_config
from .backends import Backend, Task
from .display import Display
from .layout import PLAN_FILE, ExperimentError, run_folder
from .storage import make_writable_folder
from .worker import is_finished

__all__ = ["Plan", "claim_folder", "prepare_folder", "load_plan", "run_tasks"]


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

    def tasks(self, out: Path) -> list[Task]:
        """Every run as its config and its folder inside experiment folder ``out``."""
        return [(c, run_folder(out, c)) for c in self.configs()]

    def to_json(self) -> str:
        return json.dumps({"hgrail": __version__, **asdict(self)}, indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, raw: dict[str, Any]) -> Plan:
        """The plan of :meth:`to_json`, parsed (``KeyError`` or ``TypeError`` when a key is missing or wrong)."""
        return cls(raw["scenario"], tuple(raw["systems"]), tuple(raw["seeds"]), raw["epochs"],
                   tuple(tuple(kv) for kv in raw["overrides"]))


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
        return Plan.from_json(json.loads(plan_file.read_text()))
    except (OSError, ValueError, KeyError, TypeError):
        raise ExperimentError(f"{plan_file}: missing or unreadable; is {out} an hgrail experiment folder?") from None


def run_tasks(tasks: list[Task], backend: Backend, checkpoint_every: int = 50,
              labels: list[str] | None = None) -> list[str]:
    """Run every unfinished task on ``backend`` with a live display; return each task's status."""
    labels = labels or [f"{c.system} seed {c.seed}" for c, _ in tasks]
    status = ["skipped" if is_finished(folder, c) else "" for c, folder in tasks]
    todo = [k for k, s in enumerate(status) if not s]
    display = Display(len(tasks), len(tasks) - len(todo))

    def done(k: int, s: str) -> None:
        status[todo[k]] = s
        display.finished(todo[k])

    backend.run([tasks[k] for k in todo], checkpoint_every,
                lambda k, p: display.update(todo[k], labels[todo[k]], p), done)
    display.close()
    return status
