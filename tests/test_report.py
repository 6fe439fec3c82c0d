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
from hgrail.report.metrics import bootstrap_band, first_at_least, median_iqr
from hgrail.report.statistics import (
    discovery_curve,
    iqm,
    iqm_band,
    km_median,
    logrank_p,
    probability_of_improvement,
    rank_test,
)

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
def test_rank_test_is_the_exact_mann_whitney_test():
    """Without ties the exact permutation p equals scipy's exact Mann-Whitney p; with ties it is exact too."""
    rng = np.random.default_rng(20240604)
    for _ in range(20):
        x, y = rng.permutation(14)[:rng.integers(2, 8)], rng.permutation(14)[7:] + 0.5
        assert rank_test(x, y, rng) == pytest.approx(stats.mannwhitneyu(x, y, method="exact").pvalue, rel=1e-9)
    # ties, by hand: x = [1, 1], y = [1, 2]; mid-ranks 2, 2 | 2, 4; the 6 splits give x's rank sums
    # 4, 4, 6, 4, 6, 6 (observed 4, the lowest): P(<= 4) = 1/2, two-sided p = 2 * 1/2 = 1
    assert rank_test([1, 1], [1, 2], rng) == pytest.approx(1.0)
    # x = [0, 0, 0], y = [5, 5, 5]: the most extreme of the 20 splits, p = 2/20
    assert rank_test([0, 0, 0], [5, 5, 5], rng) == pytest.approx(0.1)
    assert rank_test([4, 4], [4], rng) == 1.0 and math.isnan(rank_test([], [1], rng))
    big = rank_test(np.arange(30), np.arange(30) + 10.0, np.random.default_rng(0))  # Monte Carlo: C(60, 30) splits
    assert big == pytest.approx(stats.mannwhitneyu(np.arange(30), np.arange(30) + 10.0).pvalue, abs=0.01)


def test_probability_of_improvement():
    rng = np.random.default_rng(0)
    # lower is better: pairs (1<2, 1<3, 2=2, 2<3) -> (3 + 0.5) / 4
    pi, lo, hi = probability_of_improvement([1, 2], [2, 3], rng)
    assert pi == pytest.approx(0.875) and 0 <= lo <= pi <= hi <= 1
    assert probability_of_improvement([5, 6], [1, 2], rng)[0] == 0.0
    assert probability_of_improvement([5, 6], [1, 2], rng, lower_is_better=False)[0] == 1.0
    x, y = rng.normal(size=10), rng.normal(size=10)
    u = stats.mannwhitneyu(y, x).statistic  # U counts the pairs where y > x (x better), ties one half
    assert probability_of_improvement(x, y, rng)[0] == pytest.approx(u / 100)


def test_iqm_band_is_stratified_over_goals():
    rng = np.random.default_rng(1)
    scores = rng.random((8, 3, 5))
    scores[:, 2, :2] = np.nan  # goal 2 absent at the first two points
    mid, low, high = iqm_band(scores, np.random.default_rng(0))
    assert mid[0] == pytest.approx(stats.trim_mean(scores[:, :2, 0].ravel(), 0.25))
    assert mid[4] == pytest.approx(stats.trim_mean(scores[:, :, 4].ravel(), 0.25))
    assert np.all(low <= mid) and np.all(mid <= high)
    assert iqm([0, 1, 2, 3, 4, 5, 6, 100]) == pytest.approx(3.5)  # the outlier is trimmed
    np.testing.assert_array_equal(mid, iqm_band(scores, np.random.default_rng(0))[0])


def test_discovery_curve_censors_the_never_found():
    # 4 seeds: found at 100 and 300, two never (censored at 1500): the curve rises to 1/2 and stays
    assert discovery_curve([100, None, 300, None], 1500) == ([0.0, 100.0, 300.0, 1500.0], [0.0, 0.25, 0.5, 0.5])
    assert km_median([100, None, 300, None], 1500) == 300.0 and math.isnan(km_median([100, None, None], 1500))
    assert discovery_curve([None, None], 1500) == ([0.0, 1500.0], [0.0, 0.0])


def test_logrank_against_scipy_and_edge_cases():
    x, y = [10, 20, None, None], [400, None, None, None]
    ref = stats.logrank(stats.CensoredData(uncensored=[10, 20], right=[1500, 1500]),
                        stats.CensoredData(uncensored=[400], right=[1500] * 3))
    assert logrank_p(x, y, 1500) == pytest.approx(ref.pvalue)
    assert math.isnan(logrank_p([None], [None], 1500)) and logrank_p([7, 7], [7, 7], 1500) == 1.0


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
