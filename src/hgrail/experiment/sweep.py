"""Sweeps: scenarios x parameter grid x systems x seeds, described in one TOML file (``docs/sweeps.md``).

A sweep is a set of *cells*, one per scenario and grid point. Each cell is an ordinary experiment folder
(``experiment.json`` and ``runs/<system>/seed_<k>/``), so ``hgrail report`` and ``hgrail resume`` work on
one cell as on a ``reproduce`` folder. Layout::

    DIR/sweep.json                             what the sweep is (checked on every re-run)
    DIR/<scenario>/<key=value,...>/            one cell (``default`` when the sweep has no grid)
    DIR/report/                                the report grouped by parameter
"""

from __future__ import annotations

import itertools
import json
import math
import re
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..config import ConfigError
from ..scenarios import ScenarioError, builtin_names, load_scenario
from .layout import REPORT_DIR, SWEEP_FILE, ExperimentError
from .reproduce import Plan, claim_folder, prepare_folder

__all__ = ["Sweep", "Cell", "SweepError", "load_sweep", "parse_sweep", "prepare_sweep", "sweep_tasks", "load_cells"]

_KEYS = {"scenarios", "systems", "seeds", "epochs", "set", "grid"}
_OWN_KEYS = {"scenario", "system", "seed", "epochs"}  # a run's identity: set by the top-level keys only
MAX_RUNS = 100_000


class SweepError(ExperimentError):
    """A sweep file that cannot be used (one-line message naming the file and the key)."""


@dataclass(frozen=True)
class Cell:
    """One scenario at one grid point: an experiment folder of the sweep."""

    name: str  #: folder relative to the sweep folder
    scenario: str
    params: tuple[tuple[str, str], ...]  #: the grid point
    plan: Plan


@dataclass(frozen=True)
class Sweep:
    """A parsed, validated sweep file. Values are strings, as ``--set`` takes them."""

    scenarios: tuple[str, ...]
    systems: tuple[str, ...]
    seeds: tuple[int, ...]
    epochs: int = 0  #: 0: each scenario's own
    fixed: tuple[tuple[str, str], ...] = ()  #: the ``[set]`` table, applied to every run
    grid: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def cells(self) -> list[Cell]:
        """Every scenario x grid point, in a fixed order."""
        keys = [k for k, _ in self.grid]
        points = list(itertools.product(*(values for _, values in self.grid)))
        out = []
        for scenario in self.scenarios:
            folder = _safe(load_scenario(scenario).name)
            for point in points:
                params = tuple(zip(keys, point))
                plan = Plan(scenario, self.systems, self.seeds, self.epochs, self.fixed + params)
                out.append(Cell(f"{folder}/{_safe(point_label(params, ',') or 'default')}", scenario, params, plan))
        return out

    def to_json(self) -> str:
        return json.dumps({"hgrail": __version__, **asdict(self)}, indent=2, sort_keys=True)


def point_label(params: tuple[tuple[str, str], ...] | dict, sep: str = ", ") -> str:
    """A grid point as ``tau_max=0.2``: the last key component, or the whole key when two keys end alike."""
    items = list(params.items()) if isinstance(params, dict) else list(params)
    short = [k.rsplit(".", 1)[-1] for k, _ in items]
    names = short if len(set(short)) == len(short) else [k for k, _ in items]
    return sep.join(f"{n}={v}" for n, (_, v) in zip(names, items))


def _safe(name: str) -> str:
    """One visible folder name: no separators, no leading dot (so never ``..``), never the report's."""
    name = re.sub(r"[^A-Za-z0-9_.,=+-]", "_", name)
    return f"_{name}" if name in ("", REPORT_DIR) or name.startswith(".") else name


def _value(v: Any) -> str:
    """A TOML value as the string ``--set`` would take."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float | str):
        return str(v)
    raise TypeError


def load_sweep(path: Path) -> Sweep:
    """Read and validate a sweep file; every problem is one :class:`SweepError` line."""
    try:
        text = path.read_text()
    except OSError as err:
        raise SweepError(f"{path}: cannot read the sweep file ({err.strerror})") from None
    return parse_sweep(text, path)


def parse_sweep(text: str, path: Path) -> Sweep:
    """Validate the text of a sweep file; relative scenario paths are relative to ``path``'s folder."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{path}: not valid TOML ({err})") from None

    def fail(key: str, problem: str, fix: str = "") -> SweepError:
        return SweepError(f"{path}: {key}: {problem}" + (f"; {fix}" if fix else ""))

    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise fail(unknown[0], "unknown key", f"use only {', '.join(sorted(_KEYS))}")
    for key in ("scenarios", "systems", "seeds"):
        if key not in raw:
            raise fail(key, "missing", f"add `{key} = [...]`")
    scenarios = tuple(_scenario_ref(s, path.parent, fail) for s in _list(raw, "scenarios", str, fail))
    if len(set(scenarios)) != len(scenarios):
        raise fail("scenarios", "lists one scenario twice (after resolving paths)", "list each scenario once")
    systems = tuple(_list(raw, "systems", str, fail))
    seeds = _seeds(raw["seeds"], fail)
    epochs = raw.get("epochs", 0)
    if "epochs" in raw and (not isinstance(epochs, int) or isinstance(epochs, bool) or epochs <= 0):
        raise fail("epochs", f"must be a positive integer, got {epochs!r}", "write e.g. `epochs = 300`")
    fixed = tuple((k, _scalar(v, f"set.{k}", fail)) for k, v in _table(raw, "set", fail).items())
    grid = _grid(raw, fail)
    _check_keys([k for k, _ in fixed], [k for k, _ in grid], fail)
    sweep = Sweep(scenarios, systems, seeds, epochs, fixed, grid)
    _check_configs(sweep, fail)
    return sweep


def _check_keys(fixed: list[str], grid: list[str], fail) -> None:
    for key in fixed + grid:
        if key in _OWN_KEYS:
            raise fail(key, "is set by the top-level keys", "use scenarios, systems, seeds or epochs instead")
    both = sorted(set(fixed) & set(grid))
    if both:
        raise fail(both[0], "is in both [set] and [grid]", "keep it in one of them")


def _grid(raw: dict, fail) -> tuple[tuple[str, tuple[str, ...]], ...]:
    table = _table(raw, "grid", fail)
    if "grid" in raw and not table:
        raise fail("[grid]", "is empty", "give at least one key = [values], or remove the table")
    grid = []
    for key, values in table.items():
        if not isinstance(values, list) or not values:
            raise fail(f"grid.{key}", "needs a non-empty list of values", f'write e.g. "{key}" = [0.6, 0.2]')
        strings = tuple(_scalar(v, f"grid.{key}", fail) for v in values)
        if len(set(strings)) != len(strings):
            raise fail(f"grid.{key}", "lists a value twice", "list each value once")
        grid.append((key, strings))
    return tuple(grid)


def _list(raw: dict, key: str, kind: type, fail) -> list:
    values = raw[key]
    if not isinstance(values, list) or not values or not all(isinstance(v, kind) for v in values):
        raise fail(key, f"must be a non-empty list of {kind.__name__}", f"write e.g. `{key} = [...]`")
    if len(set(values)) != len(values):
        raise fail(key, "lists a value twice", "list each value once")
    return values


def _seeds(value: Any, fail) -> tuple[int, ...]:
    if isinstance(value, str):  # a range "0-9"
        match = re.fullmatch(r"\s*(\d+)\s*-\s*(\d+)\s*", value)
        if not match or int(match[1]) > int(match[2]):
            raise fail("seeds", f"{value!r} is not a range", 'write e.g. `seeds = "0-9"` or `seeds = [0, 1, 2]`')
        if int(match[2]) - int(match[1]) >= MAX_RUNS:
            raise fail("seeds", f"{value!r} gives more than {MAX_RUNS} seeds", "use a smaller range")
        return tuple(range(int(match[1]), int(match[2]) + 1))
    seeds = _list({"seeds": value}, "seeds", int, fail)
    if any(isinstance(s, bool) or s < 0 for s in seeds):
        raise fail("seeds", "must be non-negative integers", "write e.g. `seeds = [0, 1, 2]`")
    return tuple(seeds)


def _table(raw: dict, key: str, fail) -> dict:
    """A table with its nested tables flattened to dotted keys (``[grid.agent.experts]`` works too)."""
    table = raw.get(key, {})
    if not isinstance(table, dict):
        raise fail(key, "must be a table", f"write it as [{key}] with one dotted key per line")
    flat: dict = {}
    for k, v in table.items():
        if isinstance(v, dict):
            flat.update({f"{k}.{kk}": vv for kk, vv in _table({k: v}, k, fail).items()})
        else:
            flat[k] = v
    return flat


def _scalar(v: Any, where: str, fail) -> str:
    try:
        return _value(v)
    except TypeError:
        raise fail(where, f"{v!r} is not a number, boolean or string", "give plain values") from None


def _scenario_ref(name: str, base: Path, fail) -> str:
    """A built-in name as is; a path made absolute (relative to the sweep file), so runs find it anywhere."""
    ref = name if name in builtin_names() else str((base / name).resolve())
    try:
        load_scenario(ref)
    except ScenarioError as err:
        raise fail("scenarios", str(err)) from None
    return ref


def _check_configs(sweep: Sweep, fail) -> None:
    """Build every run's config once, so that a bad system or parameter fails before anything runs,
    and so that no two runs share a folder or compute the same thing."""
    n_runs = len(sweep.scenarios) * len(sweep.systems) * len(sweep.seeds) * math.prod(len(v) for _, v in sweep.grid)
    if n_runs > MAX_RUNS:
        raise fail("seeds", f"the sweep has {n_runs} runs, more than {MAX_RUNS}", "split it into several sweeps")
    folders: dict[str, str] = {}
    configs: dict[str, str] = {}
    for cell in sweep.cells():
        other = folders.setdefault(cell.name, cell.scenario)
        if other != cell.scenario:
            raise fail("scenarios", f"{other} and {cell.scenario} give the same folder name {cell.name!r}",
                       "rename one (its `name` key) so that their folders differ")
        try:
            runs = cell.plan.configs()
        except ConfigError as err:
            message = str(err).removeprefix("--set ")
            raise fail("systems" if message.startswith("unknown system") else "parameter", message) from None
        same = configs.setdefault(json.dumps([c.to_json() for c in runs]), cell.name)
        if same != cell.name:
            raise fail("grid", f"cells {same} and {cell.name} are the same runs", "list each value once")


def prepare_sweep(out: Path, sweep: Sweep) -> list[Cell]:
    """Create ``out`` or check it holds this very sweep; prepare every cell folder; return the cells."""
    claim_folder(out, SWEEP_FILE, sweep.to_json(), "sweep")  # first: a re-run after a failure below knows it
    cells = sweep.cells()
    for cell in cells:
        prepare_folder(out / cell.name, cell.plan)
    return cells


def load_cells(out: Path) -> list[Cell]:
    """The cells of the sweep stored in ``out`` (for ``hgrail resume`` and ``hgrail report``)."""
    try:
        raw = json.loads((out / SWEEP_FILE).read_text())
        raw.pop("hgrail", None)
        sweep = Sweep(tuple(raw["scenarios"]), tuple(raw["systems"]), tuple(raw["seeds"]), raw["epochs"],
                      tuple(tuple(kv) for kv in raw["fixed"]), tuple((k, tuple(v)) for k, v in raw["grid"]))
    except (OSError, ValueError, KeyError, TypeError):
        raise ExperimentError(f"{out / SWEEP_FILE}: missing or unreadable; is {out} an hgrail sweep?") from None
    return sweep.cells()


def sweep_tasks(out: Path, cells: list[Cell]) -> tuple[list, list[str]]:
    """Every run of every cell as (config, folder) tasks, with a display label each."""
    tasks, labels = [], []
    for cell in cells:
        point = point_label(cell.params, ",")
        cell_tasks = cell.plan.tasks(out / cell.name)
        tasks += cell_tasks
        labels += [f"{point} {c.system} seed {c.seed}".strip() for c, _ in cell_tasks]
    return tasks, labels
