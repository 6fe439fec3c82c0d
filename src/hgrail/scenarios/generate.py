"""Generated scenarios (SPEC §4.3): a random precondition DAG of a given depth over N goals, with K
schedule changes that move, remove and add preconditions and objects.

Goals sit on levels 0..depth; a goal on level l > 0 requires one or two goals of lower levels, one of
them on level l - 1, so the longest chain has exactly ``depth`` preconditions. On the tabletop the goals
are buttons (and, from four goals on, a cylinder to grab and a box to place it in, where placing needs
the grab); on reach2d they are balls. Every change keeps every present goal reachable, so the file
always passes validation. The same arguments give the same file.
"""

from __future__ import annotations

import numpy as np

__all__ = ["generate_scenario"]

_COLORS = ["orange", "green", "blue", "red", "purple", "cyan", "yellow", "pink", "brown", "white", "gray", "black"]


def _layout(env: str, n: int) -> list[tuple[float, float]]:
    """``n`` non-overlapping positions on a grid that fills the workspace."""
    if env == "tabletop":
        (x0, x1), (y0, y1), gap = (-0.36, 0.36), (0.34, 0.62), 0.10
    else:
        (x0, x1), (y0, y1), gap = (200.0, 2300.0), (300.0, 750.0), 100.0
    cols = max(1, min(n, int((x1 - x0) / gap) + 1))
    rows = -(-n // cols)
    xs = np.linspace(x0, x1, cols) if cols > 1 else np.array([(x0 + x1) / 2])
    ys = np.linspace(y1, y0, rows) if rows > 1 else np.array([(y0 + y1) / 2])
    return [(round(float(xs[i % cols]), 3), round(float(ys[i // cols]), 3)) for i in range(n)]


def _levels(n: int, depth: int, rng: np.random.Generator) -> list[int]:
    """A level per goal: every level 0..depth used at least once."""
    levels = list(range(depth + 1)) + [int(rng.integers(0, depth + 1)) for _ in range(n - depth - 1)]
    return sorted(levels)


def _requires(goal: int, levels: list[int], present: set[int], rng: np.random.Generator) -> str:
    """A precondition for ``goal``: one goal of the level below (present), maybe one more from lower."""
    lvl = levels[goal]
    if lvl == 0:
        return "true"
    below = [g for g in present if levels[g] == lvl - 1]
    lower = [g for g in present if levels[g] < lvl - 1]
    first = int(rng.choice(below))
    if lower and rng.random() < 0.5:
        other = int(rng.choice(lower))
        op = "and" if rng.random() < 0.7 else "or"
        return f"G{first + 1} {op} G{other + 1}"
    return f"G{first + 1}"


def generate_scenario(goals: int, depth: int, changes: int, seed: int, env: str = "tabletop",
                      epochs: int | None = None) -> str:
    """The TOML text of a random valid scenario."""
    if goals < 1 or not 0 <= depth < goals or changes < 0 or env not in ("tabletop", "reach2d"):
        raise ValueError("need goals >= 1, 0 <= depth < goals, changes >= 0, env tabletop|reach2d")
    if env == "tabletop" and goals > 24:
        raise ValueError("the tabletop holds at most 24 goals (buttons on a grid)")
    rng = np.random.default_rng(seed)
    epochs = epochs or 500 * (changes + 1)
    levels = _levels(goals, depth, rng)
    # From four goals on, the tabletop's two deepest goals are "grab the cylinder" (level depth - 1) and
    # "place it in the box" (level depth, requiring only the grab), so the DAG keeps its depth.
    has_cylinder = env == "tabletop" and goals >= 4 and depth >= 1
    if has_cylinder:
        levels[-2:] = [depth - 1, depth]
    n_plain = goals - 2 if has_cylinder else goals
    verb, kind = ("press", "button") if env == "tabletop" else ("touch", "ball")
    names = [f"{kind}_{i + 1}" for i in range(n_plain)]
    events = [f"{verb} {n}" for n in names] + (["grab cylinder", "place cylinder box"] if has_cylinder else [])
    # Buttons that arrive with a later change: level-0 ones, always leaving one level-0 goal present.
    level0 = [g for g in range(n_plain) if levels[g] == 0]
    n_late = min(changes, len(level0) - 1)
    late = {int(g) for g in rng.choice(level0[1:], size=n_late, replace=False)} if n_late > 0 else set()

    lines = [f'name = "generated-{env}-n{goals}-d{depth}-k{changes}-s{seed}"',
             f'description = "generated: {goals} goals, depth {depth}, {changes} changes, seed {seed}"',
             f'env = "{env}"', f"epochs = {epochs}", ""]
    lines += _objects_and_goals(env, kind, names, events, has_cylinder)
    absent: set[int] = set(late)
    for k in range(changes + 1):
        if k:
            absent = _change(absent, late, levels, n_plain, rng)
        present = [g for g in range(goals) if g not in absent]
        requires = {g: _requires(g, levels, set(present), rng) for g in present}
        if has_cylinder:
            requires[goals - 1] = f"G{goals - 1}"  # placing needs the cylinder in the gripper
        lines += ["[[phase]]", f"start_epoch = {round(k * epochs / (changes + 1))}",
                  "absent = [" + ", ".join(f'"{names[g]}"' for g in sorted(absent)) + "]", "[phase.requires]"]
        lines += [f'G{g + 1} = "{r}"' for g, r in requires.items() if r != "true"]
        lines.append("")
    return "\n".join(lines)


def _objects_and_goals(env: str, kind: str, names: list[str], events: list[str], has_cylinder: bool) -> list[str]:
    """The [[object]] and [[goal]] tables."""
    lines = []
    for i, (x, y) in enumerate(_layout(env, len(names))):
        lines += ["[[object]]", f'name = "{names[i]}"', f'kind = "{kind}"',
                  f'color = "{_COLORS[i % len(_COLORS)]}"', f"position = [{x}, {y}]", ""]
    if has_cylinder:
        for name, obj_kind in (("holder", "holder"), ("cylinder", "cylinder")):
            lines += ["[[object]]", f'name = "{name}"', f'kind = "{obj_kind}"', "position = [-0.2, 0.73]", ""]
        lines += ["[[object]]", 'name = "box"', 'kind = "box"', "position = [0.2, 0.73]", ""]
    for g, event in enumerate(events):
        lines += ["[[goal]]", f'name = "G{g + 1}"', f'description = "{event}"', f'event = "{event}"', ""]
    return lines


def _change(absent: set[int], late: set[int], levels: list[int], n_plain: int, rng: np.random.Generator) -> set[int]:
    """One change of the objects: the next late button arrives; when none is left to arrive, a level-0
    button goes away (if another level-0 one stays). The preconditions are redrawn in every phase."""
    arriving = sorted(late & absent)
    if arriving:
        return absent - {arriving[0]}
    removable = [g for g in range(n_plain) if levels[g] == 0 and g not in absent]
    if len(removable) > 1:
        return absent | {int(rng.choice(removable))}
    return absent
