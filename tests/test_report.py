"""``hgrail report`` (issue 4): every figure as PNG and SVG, a self-contained HTML file, and summary numbers
that equal what the run folders' Parquet tables give by hand; the statistics helpers against scipy."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from PIL import Image
from scipy import stats

from hgrail.cli import main
from hgrail.report.build import FIGURES
from hgrail.report.metrics import bootstrap_band, first_at_least, mann_whitney_u, median_iqr

SYSTEMS, SEEDS, EPOCHS = ("hgrail", "rnd-gd"), (0, 1), 20


@pytest.fixture(scope="module")
def experiment(tmp_path_factory) -> Path:
    """2 systems x 2 seeds x 20 epochs, evaluated every 10 epochs, with its report."""
    out = tmp_path_factory.mktemp("report") / "exp"
    code = main(["reproduce", "--out", str(out), "--systems", ",".join(SYSTEMS), "--seeds", "0-1",
                 "--epochs", str(EPOCHS), "--set", "eval_every=10", "--set", "eval_epochs=2", "--jobs", "2"])
    assert code == 0
    return out


@pytest.fixture(scope="module")
def summary(experiment) -> dict:
    return json.loads((experiment / "report/summary.json").read_text())


def table(experiment: Path, system: str, seed: int, name: str) -> list[dict]:
    return pq.read_table(experiment / f"runs/{system}/seed_{seed}/{name}.parquet").to_pylist()


def competence_by_epoch(experiment: Path, system: str, seed: int) -> dict[int, float]:
    """Mean over the evaluated goals of the test scores, per evaluation epoch."""
    scores: dict[int, list[float]] = {}
    for r in table(experiment, system, seed, "evaluation"):
        scores.setdefault(r["epoch"], []).append(r["score"])
    return {e: sum(v) / len(v) for e, v in sorted(scores.items())}


# --- files ------------------------------------------------------------------------------------------
def test_every_figure_as_png_and_svg(experiment):
    report = experiment / "report"
    for name in FIGURES:
        png, svg = report / f"{name}.png", report / f"{name}.svg"
        assert png.stat().st_size > 0 and svg.stat().st_size > 0, name
        with Image.open(png) as im:
            im.verify()
        with Image.open(png) as im:
            assert im.format == "PNG" and im.width > 0 and im.height > 0
        assert svg.read_text().lstrip().startswith("<?xml") and "<svg" in svg.read_text()


def test_report_html_is_self_contained(experiment):
    report = experiment / "report"
    page = (report / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(FIGURES)
    for url in re.findall(r"""(?:src|href)\s*=\s*['"]?([^'" >]*)""", page):
        assert not url.startswith(("http://", "https://")), url
    assert "http://" not in page and "https://" not in page
    assert (report / "summary.json").is_file() and (report / "summary.md").is_file()
    assert "H-GRAIL report" in (report / "summary.md").read_text()


def test_summary_json_is_strict_json(experiment):
    text = (experiment / "report/summary.json").read_text()

    def refuse(token: str):
        raise ValueError(f"non-JSON constant {token}")

    json.loads(text, parse_constant=refuse)


# --- numbers ----------------------------------------------------------------------------------------
def test_summary_shape(summary):
    assert summary["scenario"] == "rldm2025-tabletop"
    assert summary["epochs"] == EPOCHS
    assert summary["changes"] == [EPOCHS // 2]
    assert list(summary["systems"]) == list(SYSTEMS)
    assert summary["unfinished"] == []
    for s in summary["systems"].values():
        assert s["seeds"] == list(SEEDS)
        assert s["eval_epochs"] == [0, 10, 20]


@pytest.mark.parametrize("system", SYSTEMS)
def test_competence_per_seed_by_hand(experiment, summary, system):
    s = summary["systems"][system]
    expected = [[round(v, 4) for v in competence_by_epoch(experiment, system, seed).values()] for seed in SEEDS]
    np.testing.assert_allclose(s["competence_per_seed"], expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("system", SYSTEMS)
def test_phase_end_by_hand(experiment, summary, system):
    per_seed = {seed: competence_by_epoch(experiment, system, seed) for seed in SEEDS}
    events = table(experiment, system, SEEDS[0], "events")
    starts = [e["epoch"] for e in events if e["kind"] == "scenario_change"]
    assert starts == [0, EPOCHS // 2]
    bounds = [*starts, math.inf]
    eval_epochs = sorted(per_seed[SEEDS[0]])
    phase_end = summary["systems"][system]["phase_end"]
    assert len(phase_end) == len(starts)
    for k, pe in enumerate(phase_end):
        last = max(e for e in eval_epochs if bounds[k] <= e < bounds[k + 1])
        values = [per_seed[seed][last] for seed in SEEDS]
        assert pe["epoch"] == last
        assert pe["per_seed"] == pytest.approx([round(v, 4) for v in values], abs=1e-9)
        assert pe["mean"] == pytest.approx(sum(values) / len(values), abs=1e-12)
    assert [pe["epoch"] for pe in phase_end] == [0, EPOCHS]


@pytest.mark.parametrize("system", SYSTEMS)
def test_discovery_by_hand(experiment, summary, system):
    disc = summary["systems"][system]["discovery"]
    assert set(disc) == set(summary["goals"])
    for goal, d in disc.items():
        per_seed = []
        for seed in SEEDS:
            epochs = [e["epoch"] for e in table(experiment, system, seed, "events")
                      if e["kind"] == "discovery" and e["ground_truth"] == goal]
            per_seed.append(epochs[0] if epochs else None)
        assert d["per_seed"] == per_seed, goal
        assert d["n"] == sum(v is not None for v in per_seed)
        found = sorted(v for v in per_seed if v is not None)
        if found:
            assert d["median_iqr"][0] == pytest.approx(float(np.median(found)))
        else:
            assert d["median_iqr"] == [None, None, None] or all(math.isnan(v) for v in d["median_iqr"])


def test_summary_markdown_shows_the_phase_end_means(experiment, summary):
    md = (experiment / "report/summary.md").read_text()
    for system, s in summary["systems"].items():
        row = next(line for line in md.splitlines() if line.startswith(f"| {system} | ") and "(" in line)
        for pe in s["phase_end"]:
            assert f"{pe['mean']:.2f} ({min(pe['per_seed']):.2f}-{max(pe['per_seed']):.2f})" in row


# --- statistics -------------------------------------------------------------------------------------
def test_mann_whitney_matches_scipy_on_tied_integer_samples():
    rng = np.random.default_rng(20240604)
    checked = 0
    while checked < 300:
        x = rng.integers(0, rng.integers(2, 8), rng.integers(1, 16))
        y = rng.integers(0, rng.integers(2, 8), rng.integers(1, 16))
        if np.unique(np.concatenate((x, y))).size < 2:
            continue  # all values equal: no variance, scipy divides by zero
        u, p = mann_whitney_u(x, y)
        ref = stats.mannwhitneyu(x, y, method="asymptotic")
        assert u == pytest.approx(ref.statistic, abs=1e-9), (x, y)
        assert p == pytest.approx(ref.pvalue, rel=1e-9, abs=1e-12), (x, y)
        checked += 1


def test_mann_whitney_hand_computed():
    # x = [1, 2, 2], y = [2, 3]: ranks 1, 3, 3 | 3, 5 -> U_x = 7 - 3*4/2 = 1; mu = 3;
    # ties: one group of 3 -> sigma^2 = 3*2/12 * (6 - 24/(5*4)) = 2.4; z = (|1 - 3| - 0.5) / sqrt(2.4)
    u, p = mann_whitney_u([1, 2, 2], [2, 3])
    assert u == 1.0
    assert p == pytest.approx(math.erfc(1.5 / math.sqrt(2.4) / math.sqrt(2)), rel=1e-12)
    assert p == pytest.approx(0.3329, abs=1e-4)
    # no ties: x all below y -> U_x = 0, sigma^2 = 3*2/12 * 6 = 3
    u, p = mann_whitney_u([1, 2, 3], [4, 5])
    assert u == 0.0
    assert p == pytest.approx(math.erfc(2.5 / math.sqrt(3) / math.sqrt(2)), rel=1e-12)
    assert mann_whitney_u([4, 4], [4]) == (4.0 - 3.0, 1.0)  # no variance: p = 1
    assert all(math.isnan(v) for v in mann_whitney_u([], [1, 2]))


def test_bootstrap_band():
    rng = np.random.default_rng(7)
    scores = rng.random((10, 6))
    mean, low, high = bootstrap_band(scores, np.random.default_rng(0))
    assert mean.shape == low.shape == high.shape == (6,)
    np.testing.assert_array_equal(mean, np.mean(scores, axis=0))
    assert np.all(low <= mean) and np.all(mean <= high)
    assert np.all(low >= scores.min(axis=0)) and np.all(high <= scores.max(axis=0))
    again = bootstrap_band(scores, np.random.default_rng(0))
    for a, b in zip((mean, low, high), again):
        np.testing.assert_array_equal(a, b)


def test_first_at_least():
    epochs, values = [0, 10, 20, 30], [0.9, 0.5, 0.8, 1.0]
    assert first_at_least(epochs, values, 0.8, 0) == 0.0
    assert first_at_least(epochs, values, 0.8, 5) == 15.0  # epoch 20, counted from 5
    assert first_at_least(epochs, values, 0.95, 0) == 30.0
    assert first_at_least(epochs, values, 0.8, 25) == 5.0
    assert math.isnan(first_at_least(epochs, values, 1.1, 0))
    assert math.isnan(first_at_least(epochs, values, 0.8, 31))


def test_median_iqr():
    assert median_iqr([5, 1, 4, 2, 3]) == (3.0, 2.0, 4.0)
    assert median_iqr([1.0, math.nan, 3.0, math.inf]) == (2.0, 1.5, 2.5)  # finite values only
    assert median_iqr([7]) == (7.0, 7.0, 7.0)
    assert all(math.isnan(v) for v in median_iqr([]))
    assert all(math.isnan(v) for v in median_iqr([math.nan]))


# --- errors -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("layout", ["empty", "no finished run"])
def test_report_without_runs_is_one_line_exit_2(tmp_path, capsys, layout):
    if layout == "no finished run":
        (tmp_path / "runs/hgrail/seed_0").mkdir(parents=True)
    code = main(["report", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("hgrail: error:"), err
    assert str(tmp_path) in err
    assert not (tmp_path / "report").exists()
