"""Issue 14, item 8: a property-based fuzz test of the command line (hypothesis).

Random ``--set`` values, sweep files and scenario files. Every input is either accepted (the run gets as far
as its first epoch, which the test stops) or rejected with one line on stderr, exit code 2, and nothing
written. An uncaught exception (a traceback for the user) fails the test.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from hgrail.cli import main
from hgrail.config import ExperimentConfig
from hgrail.experiment.driver import Run
from test_cli import VALID

# 3 tests x 60 cases, about 4 s in all (each case parses, validates and builds at most a Run); a longer hunt:
# HGRAIL_FUZZ_CASES=3000 pytest tests/test_fuzz_cli.py
CASES = int(os.environ.get("HGRAIL_FUZZ_CASES", "60"))
SETTINGS = settings(max_examples=CASES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


class Accepted(BaseException):
    """Raised where the accepted input would start computing (never caught by the CLI)."""


def _keys(config, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        out += _keys(value, f"{prefix}{f.name}.") if dataclasses.is_dataclass(value) else [prefix + f.name]
    return out


KEYS = _keys(ExperimentConfig())
VALUES = st.one_of(st.integers(-10**6, 10**6).map(str), st.sampled_from(["nan", "inf", "-inf", "1e308", "-0", "",
                   "true", "false", "yes", "0.5", "exact", "given", "oracle", "symbolic", "G1", "[1]"]),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=8))
SET_ITEMS = st.one_of(st.tuples(st.sampled_from(KEYS), VALUES).map("=".join),
                      st.tuples(st.sampled_from(KEYS) | st.text(max_size=12), VALUES).map("=".join),
                      st.text(max_size=16))


def cli(*argv: str) -> tuple[int | None, str]:
    """(exit code, stderr) of ``hgrail argv``; the code is None when the input was accepted."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(list(argv))
        except Accepted:
            code = None
    return code, err.getvalue()


def check(code: int | None, err: str, folder: Path, written: set[str]) -> None:
    """Accepted, or rejected in one line with exit 2 and no new file under ``folder``."""
    event("accepted" if code is None else "rejected")  # pytest --hypothesis-show-statistics shows the mix
    if code is None:
        return
    assert code == 2 and err.count("\n") == 1 and err.startswith("hgrail: error: "), err
    assert {str(p) for p in folder.rglob("*")} == written, err


@pytest.fixture(autouse=True)
def stop_at_first_epoch(monkeypatch):
    def accepted(*args, **kwargs):
        raise Accepted

    monkeypatch.setattr(Run, "step", accepted)
    monkeypatch.setattr("hgrail.experiment.reproduce.run_tasks", _build_then_accept)


def _build_then_accept(tasks, *args, **kwargs):
    """A sweep's runs, as each worker would start them, then stop."""
    seen = set()
    for config, _ in tasks:
        if (key := dataclasses.replace(config, seed=0)) not in seen:
            seen.add(key)
            Run(config)
    raise Accepted


@SETTINGS
@given(items=st.lists(SET_ITEMS, min_size=1, max_size=3))
def test_run_with_random_set_values(items):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        argv = ["run", "--epochs", "3", "--out", str(folder / "run")]
        for item in items:
            argv += ["--set", item]
        check(*cli(*argv), folder, set())


SWEEP_VALUES = st.one_of(st.integers(-3, 400), st.floats(-1.0, 2.0), st.booleans(), st.text(max_size=6),
                         st.sampled_from(["0-1", "1-0", "hgrail", "s-gd", "rnd-gd", "rldm2025-tabletop",
                                          "icdl2022-reach", "nowhere.toml"]))
SWEEP_LISTS = st.lists(SWEEP_VALUES, max_size=3) | SWEEP_VALUES


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(map(_toml, value)) + "]"
    return repr(value)


@st.composite
def sweep_files(draw) -> str:
    """A sweep file around a valid core, with keys dropped, replaced or added, and random [set]/[grid] tables."""
    top = {"scenarios": ["icdl2022-reach"], "systems": ["hgrail"], "seeds": [0], "epochs": 2}
    for key in draw(st.lists(st.sampled_from([*top, "bogus"]), max_size=3)):
        if draw(st.booleans()):
            top.pop(key, None)
        else:
            top[key] = draw(SWEEP_LISTS)
    lines = [f"{k} = {_toml(v)}" for k, v in top.items()]
    for table in draw(st.lists(st.sampled_from(["set", "grid"]), max_size=2, unique=True)):
        lines.append(f"[{table}]")
        for key in draw(st.lists(st.sampled_from(KEYS) | st.text(min_size=1, max_size=6), max_size=2, unique=True)):
            lines.append(f"{_toml(key)} = {_toml(draw(SWEEP_LISTS))}")
    return "\n".join(lines) + "\n"


@SETTINGS
@given(text=sweep_files())
def test_sweep_with_random_files(text):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "sweep.toml").write_text(text)
        check(*cli("sweep", str(folder / "sweep.toml"), "--out", str(folder / "out"), "--jobs", "1"),
              folder, {str(folder / "sweep.toml")})


LINES = VALID.splitlines()
ASSIGNMENTS = [i for i, line in enumerate(LINES) if "=" in line and not line.lstrip().startswith("#")]
TOML_VALUES = st.one_of(st.integers(-5, 2000).map(str), st.floats(-2.0, 2.0).map(repr),
                        st.sampled_from(['"G1"', '"G7"', '"G1 and ("', '"not G2"', '"true"', '"absent"', "true",
                                         "[]", '["G1", "G1"]', '[["G5", "G6"]]', "nan", "-inf", "{}", '"x"']),
                        st.text(max_size=6).map(_toml))


@st.composite
def scenario_files(draw) -> str:
    """The built-in scenario with 1-3 of its lines deleted, duplicated or given another value."""
    lines = list(LINES)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.sampled_from(ASSIGNMENTS))
        action = draw(st.sampled_from(["value", "value", "delete", "duplicate"]))
        if action == "delete":
            lines[i] = ""
        elif action == "duplicate":
            lines[i] = lines[i] + "\n" + lines[i]
        else:
            lines[i] = lines[i].split("=", 1)[0] + "= " + draw(TOML_VALUES)
    return "\n".join(lines) + "\n"


@SETTINGS
@given(text=scenario_files())
def test_run_with_random_scenario_files(text):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "s.toml").write_text(text)
        check(*cli("run", "--scenario", str(folder / "s.toml"), "--epochs", "3", "--out", str(folder / "run")),
              folder, {str(folder / "s.toml")})
