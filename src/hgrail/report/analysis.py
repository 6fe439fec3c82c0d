"""From run tables to the report's numbers: curves, discovery epochs, recovery, the paper's claims (SPEC §8)."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..scenarios import Scenario
from ..scenarios.formula import names
from .load import Experiment, RunData
from .metrics import first_at_least, forgetting, median_iqr
from .statistics import discovery_curve, iqm_band, km_median, logrank_p, probability_of_improvement, rank_test

__all__ = ["SystemCurves", "curves", "discovery_epochs", "change_epochs", "deep_goals", "analyse"]

THRESHOLD = 0.8  # "high competence" (issue: agent, acceptance)


@dataclass
class SystemCurves:
    """Evaluation curves of one system: ``(n_seeds, n_points)`` matrices over ``epochs``."""

    epochs: NDArray[np.int64]
    mean: NDArray[np.float64]  #: competence over the discoverable goals
    per_goal: dict[str, NDArray[np.float64]]  #: NaN where the goal is absent


def curves(runs: list[RunData], goals: list[str]) -> SystemCurves:
    """Competence curves of every seed of a system."""
    epochs = sorted({r["epoch"] for r in runs[0].evaluation})
    mean = np.full((len(runs), len(epochs)), np.nan)
    per_goal = {g: np.full((len(runs), len(epochs)), np.nan) for g in goals}
    col = {e: i for i, e in enumerate(epochs)}
    for i, run in enumerate(runs):
        by_epoch: dict[int, list[float]] = {}
        for r in run.evaluation:
            by_epoch.setdefault(r["epoch"], []).append(r["score"])
            per_goal[r["goal"]][i, col[r["epoch"]]] = r["score"]
        for e, scores in by_epoch.items():
            mean[i, col[e]] = float(np.mean(scores))
    return SystemCurves(np.array(epochs), mean, per_goal)


def discovery_epochs(run: RunData) -> dict[str, int]:
    """First epoch at which each ground-truth goal got a GR-M unit."""
    out: dict[str, int] = {}
    for e in run.events:
        if e["kind"] == "discovery" and e["ground_truth"]:
            out.setdefault(e["ground_truth"], e["epoch"])
    return out


def change_epochs(run: RunData) -> list[int]:
    """Epochs at which the scenario changed (phase > 0)."""
    return [e["epoch"] for e in run.events if e["kind"] == "scenario_change" and e["phase"] > 0]


def _depth(scenario: Scenario, goal: str, phase: int, seen: frozenset[str] = frozenset()) -> int:
    formula = scenario.phases[phase].requires.get(goal, True)
    deps = names(formula) - seen - {goal}
    return 0 if not deps else 1 + max(_depth(scenario, d, phase, seen | {goal}) for d in deps)


def deep_goals(scenario: Scenario) -> list[str]:
    """Goals with preconditions of depth >= 2 in every phase where they are present (G5, G6 of the paper)."""
    out = []
    for goal in scenario.goals:
        phases = [k for k in range(len(scenario.phases)) if scenario.goal_present(goal, k)]
        if phases and all(_depth(scenario, goal.name, k) >= 2 for k in phases):
            out.append(goal.name)
    return out


def analyse(experiment: Experiment) -> dict:
    """Every number of the report, as plain data (``summary.json``)."""
    scenario = experiment.scenario
    goals = [g.name for g in scenario.goals]
    first = next(iter(experiment.runs.values()))[0]
    n_epochs = max(r["epoch"] for r in first.evaluation)
    changes = change_epochs(first)
    bounds = [0, *changes, n_epochs + 1]
    never = n_epochs + 1  # an undiscovered goal ranks after every discovery
    rng = np.random.default_rng(0)  # the bootstraps and Monte Carlo tests: the same report every time
    systems: dict[str, dict] = {}
    for system, runs in experiment.runs.items():
        c = curves(runs, goals)
        disc = {g: [discovery_epochs(r).get(g) for r in runs] for g in goals}
        phase_end = [_phase_end(c, bounds, k) for k in range(len(bounds) - 1)]
        first_high = [first_at_least(c.epochs, row, THRESHOLD, 0) for row in c.mean]
        recovery = [first_at_least(c.epochs, row, THRESHOLD, changes[0]) for row in c.mean] if changes else []
        phase0 = c.epochs < (changes[0] if changes else n_epochs + 1)
        systems[system] = {
            "seeds": [r.seed for r in runs],
            "eval_epochs": c.epochs.tolist(),
            "competence_per_seed": np.round(c.mean, 4).tolist(),
            "discovery": {g: _discovery(v, n_epochs) for g, v in disc.items()},
            "iqm": _iqm(c, goals, rng),
            "phase_end": phase_end,
            "first_high": first_high,
            "auc_phase0": np.nanmean(c.mean[:, phase0], axis=1).round(4).tolist(),
            "recovery": recovery,
            "wall_time_s": [r.meta["wall_time_s"] for r in runs],
            "motivation_share": _motivation_share(runs, n_epochs),
            "temperature": _temperature(runs, n_epochs),
            "curricula": _curricula(runs, bounds),
            "forgetting": [[list(f) for f in forgetting(r.evaluation)] for r in runs],
            "mastered": _mastered(runs, bounds),
        }
    return {"scenario": scenario.name, "epochs": n_epochs, "changes": changes, "goals": goals,
            "deep_goals": deep_goals(scenario), "threshold": THRESHOLD, "systems": systems,
            "claims": _claims(systems, deep_goals(scenario), never, rng), "logrank": _logrank(systems, goals, n_epochs),
            "unfinished": experiment.unfinished}


def _discovery(found: list[int | None], end: int) -> dict:
    """Discovery epochs of one goal over seeds: as observed, and as censored data (Kaplan-Meier)."""
    epochs, share = discovery_curve(found, end)
    return {"per_seed": found, "n": sum(x is not None for x in found),
            "median_iqr": median_iqr([x for x in found if x is not None]),
            "km_median": km_median(found, end), "km": {"epochs": epochs, "share": share}}


def _iqm(c: SystemCurves, goals: list[str], rng: np.random.Generator) -> dict[str, list[float]]:
    """Fig. 3a as rliable draws it: IQM over seeds x goals, 95% stratified-bootstrap CI (goals are the strata)."""
    scores = np.stack([c.per_goal[g] for g in goals], axis=1)  # (n_seeds, n_goals, n_points)
    mid, low, high = iqm_band(scores, rng)
    return {"iqm": mid.round(4).tolist(), "low": low.round(4).tolist(), "high": high.round(4).tolist()}


def _logrank(systems: dict[str, dict], goals: list[str], end: int) -> dict[str, dict[str, float]]:
    """Per goal, the log-rank p-value of H-GRAIL's discovery epochs against each baseline's."""
    if "hgrail" not in systems:
        return {}
    h = systems["hgrail"]["discovery"]
    return {g: {other: logrank_p(h[g]["per_seed"], o["discovery"][g]["per_seed"], end)
                for other, o in systems.items() if other != "hgrail"} for g in goals}


def _phase_end(c: SystemCurves, bounds: list[int], k: int) -> dict:
    """Competence at the last evaluation of phase ``k`` (the run's last one for the last phase). A phase
    shorter than ``eval_every`` may hold no evaluation: its epoch is None and its scores NaN."""
    cols = [i for i, e in enumerate(c.epochs) if bounds[k] <= e < bounds[k + 1]]
    if k == len(bounds) - 2:
        cols = [len(c.epochs) - 1]
    if not cols:
        return {"epoch": None, "per_seed": [math.nan] * len(c.mean), "mean": math.nan}
    last = cols[-1]
    return {"epoch": int(c.epochs[last]), "per_seed": c.mean[:, last].round(4).tolist(),
            "mean": float(np.nanmean(c.mean[:, last]))}


def _mastered(runs: list[RunData], bounds: list[int]) -> dict[str, float]:
    """Share of goal x phase pairs (over seeds) whose test score reached THRESHOLD before the phase ended."""
    hits: dict[str, list[bool]] = {}
    for run in runs:
        for k in range(len(bounds) - 1):
            best: dict[str, float] = {}
            for r in run.evaluation:
                if bounds[k] <= r["epoch"] < bounds[k + 1]:
                    best[r["goal"]] = max(best.get(r["goal"], 0.0), r["score"])
            for goal, score in best.items():
                hits.setdefault(f"{goal}@{k}", []).append(score >= THRESHOLD)
    return {key: float(np.mean(v)) for key, v in hits.items()}


def _binned(runs: list[RunData], n_epochs: int, value, width: int = 50) -> list[float]:
    bins = [[] for _ in range(math.ceil(n_epochs / width))]
    for run in runs:
        for r in run.epochs:
            v = value(r)
            if v is not None and not math.isnan(v):
                bins[min(r["epoch"] // width, len(bins) - 1)].append(v)
    return [float(np.mean(b)) if b else math.nan for b in bins]


def _motivation_share(runs: list[RunData], n_epochs: int) -> list[float]:
    return _binned(runs, n_epochs, lambda r: float(r["motivation"] == "discovery"))


def _temperature(runs: list[RunData], n_epochs: int) -> list[float]:
    return _binned(runs, n_epochs, lambda r: r.get("temperature") if r["motivation"] == "competence" else None)


def _curricula(runs: list[RunData], bounds: list[int]) -> list[dict[str, list]]:
    """Per phase, per ground-truth goal: the most common greedy sub-goal chain at the phase's last evaluation."""
    out = []
    for k in range(len(bounds) - 1):
        chains: dict[str, Counter] = {}
        for run in runs:
            rows = [e for e in run.events if e["kind"] == "curriculum" and bounds[k] <= e["epoch"] < bounds[k + 1]]
            if not rows:
                continue
            last = max(e["epoch"] for e in rows)
            for e in rows:
                if e["epoch"] == last:
                    chains.setdefault(e["ground_truth"], Counter())[e["detail"]] += 1
        out.append({g: list(c.most_common(1)[0]) for g, c in sorted(chains.items())})
    return out


def _claims(systems: dict[str, dict], deep: list[str], never: int, rng: np.random.Generator) -> list[dict]:
    """The three claims of SPEC §8, H-GRAIL against each baseline: each with its probability of improvement
    (95% bootstrap CI) and a two-sided p-value. Claims 1-2 (epochs to reach 0.8; "never" ties last, as a
    common censoring time) use the exact permutation Mann-Whitney test; claim 3 (discovery epochs,
    censored at the run's end) the log-rank test, and compares Kaplan-Meier medians."""
    if "hgrail" not in systems:
        return []
    h = systems["hgrail"]
    nan_to = lambda v: [never if (x is None or math.isnan(x)) else x for x in v]  # noqa: E731
    claims = []
    for other, o in systems.items():
        if other == "hgrail":
            continue
        high_h, high_o = nan_to(h["first_high"]), nan_to(o["first_high"])
        p = rank_test(high_h, high_o, rng)
        claims.append({
            "claim": 1, "against": other, "text": "reaches high competence sooner", "test": "permutation",
            "hgrail": {"first_high_median": float(np.median(high_h)), "reached": sum(x < never for x in high_h),
                       "auc_phase0_mean": float(np.mean(h["auc_phase0"]))},
            "baseline": {"first_high_median": float(np.median(high_o)), "reached": sum(x < never for x in high_o),
                         "auc_phase0_mean": float(np.mean(o["auc_phase0"]))},
            "pi": list(probability_of_improvement(high_h, high_o, rng)), "p": p,
            "p_auc": rank_test(h["auc_phase0"], o["auc_phase0"], rng),
            "holds": bool(np.median(high_h) < np.median(high_o) and p < 0.05),
        })
        if h["recovery"]:
            rec_h, rec_o = nan_to(h["recovery"]), nan_to(o["recovery"])
            p = rank_test(rec_h, rec_o, rng)
            claims.append({
                "claim": 2, "against": other, "text": "recovers sooner after the change", "test": "permutation",
                "hgrail": {"recovery_median": float(np.median(rec_h)),
                           "recovered": sum(not math.isnan(x) for x in h["recovery"])},
                "baseline": {"recovery_median": float(np.median(rec_o)),
                             "recovered": sum(not math.isnan(x) for x in o["recovery"])},
                "pi": list(probability_of_improvement(rec_h, rec_o, rng)), "p": p,
                "holds": bool(np.median(rec_h) < np.median(rec_o) and p < 0.05),
            })
        for g in deep:
            d_h, d_o = h["discovery"][g], o["discovery"][g]
            p = logrank_p(d_h["per_seed"], d_o["per_seed"], never - 1)
            med_h, med_o = (math.inf if math.isnan(d["km_median"]) else d["km_median"] for d in (d_h, d_o))
            claims.append({
                "claim": 3, "against": other, "goal": g, "text": f"discovers {g} earlier", "test": "log-rank",
                "hgrail": {"km_median": d_h["km_median"], "n": d_h["n"]},
                "baseline": {"km_median": d_o["km_median"], "n": d_o["n"]},
                "pi": list(probability_of_improvement(nan_to(d_h["per_seed"]), nan_to(d_o["per_seed"]), rng)),
                "p": p, "holds": bool(med_h < med_o and p < 0.05),
            })
    return claims
