"""``hgrail report DIR``: figures (PNG + SVG), ``summary.json``, ``summary.md`` and a self-contained
``report.html`` in ``DIR/report/``, from the run folders alone."""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..experiment.layout import REPORT_DIR
from ..experiment.storage import atomic_write
from .analysis import analyse, curves
from .figures import (
    competence_figure,
    curricula_figure,
    discovery_figure,
    discovery_km_figure,
    iqm_figure,
    motivation_figure,
    per_goal_figure,
)
from .load import load_experiment

__all__ = ["build_report", "summary_markdown", "write_report"]


def _fmt_number(v: float | None, digits: int = 0) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.{digits}f}"


def _p(v: float) -> str:
    return "-" if math.isnan(v) else (f"{v:.2g}" if v >= 0.001 else f"{v:.1e}")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def _claim_cells(c: dict, fmt, threshold: float) -> list[str]:
    if c["claim"] == 1:
        h, b = (f"first >= {threshold}: {fmt(c[k]['first_high_median'])} ({c[k]['reached']} reached); "
                f"phase-0 mean {c[k]['auc_phase0_mean']:.2f}" for k in ("hgrail", "baseline"))
    elif c["claim"] == 2:
        h, b = (f"{fmt(c[k]['recovery_median'])} ({c[k]['recovered']} recovered)" for k in ("hgrail", "baseline"))
    else:
        h, b = (f"KM median {fmt(c[k]['km_median'])} ({c[k]['n']} found)" for k in ("hgrail", "baseline"))
    pi, lo, hi = c["pi"]
    return [f"{c['claim']}: {c['text']}", c["against"], h, b, f"{pi:.2f} [{lo:.2f}, {hi:.2f}]", _p(c["p"]),
            c["test"], "yes" if c["holds"] else "no"]


def _claims_section(s: dict, fmt) -> list[str]:
    out = ["## The claims of SPEC §8 (H-GRAIL vs each baseline)", ""]
    out += _table(["claim", "against", "H-GRAIL", "baseline", "P(H-GRAIL better) [95% CI]", "p", "test", "holds"],
                  [_claim_cells(c, fmt, s["threshold"]) for c in s["claims"]])
    auc = "; ".join(f"{c['against']} p = {_p(c['p_auc'])}" for c in s["claims"] if c["claim"] == 1)
    return out + ["",
                  "P(H-GRAIL better): the probability that a random H-GRAIL seed does better (sooner) than a random "
                  "baseline seed, ties counting one half, with a 95% percentile-bootstrap CI (Agarwal et al. 2021). "
                  "p: two-sided; permutation = exact permutation Mann-Whitney test on mid-ranks (epochs never "
                  f"reached tie last, as {s['epochs'] + 1}); log-rank = discovery epochs as censored data (never "
                  f"discovered: censored at {s['epochs']}), medians from Kaplan-Meier. Mean competence in phase 0, "
                  f"permutation test: {auc}.", ""]


def _discovery_km_section(s: dict, fmt) -> list[str]:
    systems = list(s["systems"])
    others = [x for x in systems if x != "hgrail"]
    header = ["goal", *(f"{x} KM median" for x in systems), *(f"log-rank p vs {x}" for x in others if s["logrank"])]
    rows = [[g, *(fmt(s["systems"][x]["discovery"][g]["km_median"]) for x in systems),
             *(_p(s["logrank"][g][x]) for x in others if s["logrank"])] for g in s["goals"]]
    return ["## Discovery as censored data (Kaplan-Meier median epoch; -: fewer than half of the seeds found it)", "",
            *_table(header, rows), ""]


def _phase_end_cell(pe: dict) -> str:
    if pe["epoch"] is None:  # a phase shorter than eval_every
        return "-"
    return f"{pe['mean']:.2f} ({min(pe['per_seed']):.2f}-{max(pe['per_seed']):.2f})"


def summary_markdown(s: dict) -> str:
    """The tables of the report as Markdown."""
    systems = list(s["systems"])

    def fmt(v: float | None, digits: int = 0) -> str:  # epochs past the end read "never"
        if v is not None and not (isinstance(v, float) and math.isnan(v)) and v > s["epochs"]:
            return "never"
        return _fmt_number(v, digits)

    runs = ", ".join(f"{k} (n={len(v['seeds'])})" for k, v in s["systems"].items())
    out = [f"# H-GRAIL report: {s['scenario']}", "",
           f"{runs}; {s['epochs']} epochs; scenario change at {', '.join(map(str, s['changes'])) or 'none'}; "
           f"high competence = {s['threshold']}.", ""]
    if s["unfinished"]:
        out += [f"Unfinished runs (not included): {', '.join(s['unfinished'])}", ""]
    if s["claims"]:
        out += _claims_section(s, fmt)
    out += ["## Discovery epochs (median [IQR], discovered/seeds)", ""]
    rows = []
    for g in s["goals"]:
        cells = [g]
        for system in systems:
            d = s["systems"][system]["discovery"][g]
            med, q1, q3 = d["median_iqr"]
            cells.append(f"{fmt(med)} [{fmt(q1)}-{fmt(q3)}] ({d['n']}/{len(d['per_seed'])})")
        rows.append(cells)
    out += _table(["goal", *systems], rows)
    out += ["", *_discovery_km_section(s, fmt)]
    ends = s["systems"][systems[0]]["phase_end"]
    out += ["", "## Competence over the discoverable goals at the end of each phase (mean; min-max over seeds)", ""]
    out += _table(["system", *(f"phase {k} (" + (f"epoch {pe['epoch']})" if pe["epoch"] is not None
                                                 else "no evaluation)") for k, pe in enumerate(ends))],
                  [[system, *(_phase_end_cell(pe) for pe in s["systems"][system]["phase_end"])] for system in systems])
    if s["changes"]:
        out += ["", f"## Epochs to recover to {s['threshold']} after the change at {s['changes'][0]}", ""]
        rows = []
        for system in systems:
            rec = s["systems"][system]["recovery"]
            ok = sorted(x for x in rec if not math.isnan(x))
            # the median over the seeds that recovered (the claims rank the others last)
            rows.append([system, fmt(float(np.median(ok)) if ok else math.nan), f"{len(ok)}/{len(rec)}",
                         ", ".join(fmt(x) for x in rec)])
        out += _table(["system", "median", "recovered", "per seed"], rows)
    out += ["", "## Mastery and forgetting", "",
            f"Mastered: share of goal x phase pairs (all seeds) whose test score reached {s['threshold']} "
            "before the phase ended. Forgotten: a goal that scored >= 0.9 and later < 0.5 at two consecutive "
            "evaluations of the same phase (a world that did not change).", ""]
    rows = []
    for system in systems:
        m, lost = s["systems"][system]["mastered"], s["systems"][system]["forgetting"]
        rows.append([system, f"{sum(m.values()) / max(len(m), 1):.0%}", str(sum(map(len, lost))),
                     f"{sum(bool(x) for x in lost)}/{len(lost)}"])
    out += _table(["system", "mastered", "forgotten (goals)", "runs with forgetting"], rows)
    out += ["", "## Cost", ""]
    out += _table(["system", "wall time per run (s)"],
                  [[system, f"{sum(w) / len(w):.1f} (min {min(w):.1f}, max {max(w):.1f})"]
                   for system in systems for w in [s["systems"][system]["wall_time_s"]]])
    return "\n".join(out) + "\n"


FIGURES = {
    "fig3a_competence": "Fig. 3a: competence over the discoverable goals",
    "fig3a_iqm": "Fig. 3a as IQM over seeds x goals, 95% stratified-bootstrap CI",
    "competence_per_goal": "Competence per goal",
    "fig3b_discovery": "Fig. 3b: discovery epochs",
    "discovery_km": "Cumulative discovery per goal (Kaplan-Meier; never-discovered seeds censored at the end)",
    "curricula": "Learned curricula at the end of each phase",
    "motivation": "Motivation choices and sub-goal temperatures",
}


def build_report(folder: Path) -> Path:
    """Write ``folder/report/``; return its path."""
    experiment = load_experiment(folder)
    summary = analyse(experiment)
    out = folder / REPORT_DIR
    out.mkdir(exist_ok=True)
    goals = summary["goals"]
    per_goal = {system: curves(runs, goals).per_goal for system, runs in experiment.runs.items()}
    figures = {
        "fig3a_competence": competence_figure(summary),
        "fig3a_iqm": iqm_figure(summary),
        "competence_per_goal": per_goal_figure(summary, per_goal),
        "fig3b_discovery": discovery_figure(summary),
        "discovery_km": discovery_km_figure(summary),
        "curricula": curricula_figure(summary, experiment.scenario),
        "motivation": motivation_figure(summary),
    }
    write_report(out, f"H-GRAIL report: {summary['scenario']}", summary, summary_markdown(summary),
                 figures, FIGURES)
    return out


def write_report(out: Path, title: str, summary: dict, markdown: str, figures: dict, captions: dict[str, str]) -> None:
    """Each figure as PNG and SVG, summary.json (strict), summary.md and a self-contained report.html."""
    images = {}
    for name, fig in figures.items():
        for ext in ("png", "svg"):
            atomic_write(out / f"{name}.{ext}", lambda p, fig=fig, ext=ext: fig.savefig(p, dpi=110, format=ext))
        plt.close(fig)
        images[name] = base64.b64encode((out / f"{name}.png").read_bytes()).decode()
    atomic_write(out / "summary.json",
                 lambda p: p.write_text(json.dumps(_strict(summary), indent=1, allow_nan=False) + "\n"))
    atomic_write(out / "summary.md", lambda p: p.write_text(markdown))
    atomic_write(out / "report.html", lambda p: p.write_text(_html(title, markdown, images, captions)))


def _strict(v):
    """NaN (never reached, undiscovered) as null, so that summary.json is strict JSON."""
    if isinstance(v, dict):
        return {k: _strict(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_strict(x) for x in v]
    return None if isinstance(v, float) and math.isnan(v) else v


def _markdown_to_html(markdown: str) -> str:
    """Just what summary_markdown writes: headings, paragraphs and pipe tables."""
    parts, rows = [], []
    for line in markdown.splitlines():
        if line.startswith("|"):
            if not line.startswith("|---"):
                rows.append("<tr>" + "".join(f"<td>{html.escape(c.strip())}</td>" for c in line.strip("|").split("|"))
                            + "</tr>")
            continue
        if rows:
            parts.append("<table>" + "".join(rows) + "</table>")
            rows = []
        if line.startswith("## "):
            parts.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            parts.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line:
            parts.append(f"<p>{html.escape(line)}</p>")
    if rows:
        parts.append("<table>" + "".join(rows) + "</table>")
    return "".join(parts)


def _html(title: str, markdown: str, images: dict[str, str], captions: dict[str, str]) -> str:
    """A single file that opens offline: figures embedded as base64, tables rendered from the Markdown."""
    figs = "".join(f"<figure><img alt='{html.escape(t)}' src='data:image/png;base64,{images[n]}'>"
                   f"<figcaption>{html.escape(t)}</figcaption></figure>" for n, t in captions.items())
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:1em 0}td{border:1px solid #ccc;padding:3px 8px;font-size:13px}"
             "tr:first-child td{font-weight:bold;background:#f3f3f3}img{max-width:100%}figcaption{color:#555}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body>"
            + _markdown_to_html(markdown) + figs + "</body></html>\n")
