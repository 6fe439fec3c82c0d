"""The folder layout (one module names every place) and the import graph of the experiment and report layers."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from hgrail.config import ExperimentConfig
from hgrail.experiment.layout import run_folder, run_folders, run_name

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "hgrail"


def _imports(path: Path) -> set[str]:
    """The hgrail modules a file imports (top-level, lazy and type-only imports alike)."""
    here = path.relative_to(PACKAGE.parent).with_suffix("").parts
    package = here[:-1] if here[-1] != "__init__" else here[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = ".".join(package[: len(package) - node.level + 1]) if node.level else ""
            module = ".".join(p for p in (base, node.module or "") if p)
            for alias in node.names:
                name = f"{module}.{alias.name}"
                out.add(name if (PACKAGE.parent / name.replace(".", "/")).with_suffix(".py").exists() else module)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return {m for m in out if m.startswith("hgrail.")}


def _graph(*layers: str) -> dict[str, set[str]]:
    files = [p for layer in layers for p in (PACKAGE / layer).glob("*.py")]
    names = {".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts): p for p in files}
    return {name: _imports(path) & set(names) for name, path in names.items()}


def test_experiment_and_report_modules_import_each_other_without_a_cycle():
    graph = _graph("experiment", "report")
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph[module]):
            assert state.get(target) != 1, f"import cycle: {' -> '.join([*path, module, target])}"
            if target not in state:
                visit(target, [*path, module])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [])
    assert "hgrail.experiment.backends" in graph["hgrail.experiment.reproduce"]  # the graph was read at all


def test_the_experiment_layer_never_imports_the_report():
    graph = _graph("experiment", "report")
    upward = {(m, t) for m, targets in graph.items() if m.startswith("hgrail.experiment")
              for t in targets if t.startswith("hgrail.report")}
    assert not upward


@pytest.mark.parametrize("cell", ["", "rldm2025-tabletop/default", "runs/default"])
def test_a_run_is_named_without_its_runs_level(tmp_path, cell):
    out = tmp_path / "exp"
    folder = run_folder(out / cell if cell else out, ExperimentConfig(system="s-gd", seed=3))
    assert run_name(out, folder) == "/".join(p for p in (cell, "s-gd/seed_3") if p)


def test_run_folders_are_in_system_then_numeric_seed_order(tmp_path):
    for system, seed in [("s-gd", 10), ("hgrail", 2), ("s-gd", 2), ("hgrail", 10)]:
        run_folder(tmp_path, ExperimentConfig(system=system, seed=seed)).mkdir(parents=True)
    assert [run_name(tmp_path, f) for _, f in run_folders(tmp_path)] == [
        "hgrail/seed_2", "hgrail/seed_10", "s-gd/seed_2", "s-gd/seed_10"]


def test_a_folder_without_runs_is_named_in_the_message(tmp_path):
    with pytest.raises(FileNotFoundError, match="no runs/ folder"):
        run_folders(tmp_path)
