"""The ``hgrail`` command line: one program, one subcommand per job.

Every error caused by the input (a bad scenario file, an unknown option, an existing output folder)
is one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from .config import ConfigError, ExperimentConfig, apply_overrides
from .robot.link import SafetyStop
from .robot.robot_file import RobotFileError
from .scenarios import Scenario, ScenarioError, builtin_names, load_scenario
from .scenarios.describe import describe

__all__ = ["main"]


class UsageError(Exception):
    """A problem with the command line or its inputs (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hgrail", description="H-GRAIL: open-ended learning of goals, skills and curricula.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    demo = sub.add_parser("demo", help="run an environment with a random policy and save camera frames")
    demo.add_argument("--scenario", default="rldm2025-tabletop", help="built-in name or TOML path")
    demo.add_argument("--epochs", type=int, default=20, help="epochs of the random policy (default 20)")
    demo.add_argument("--seed", type=_seed, default=0)
    demo.add_argument("--out", type=Path, default=Path("runs/demo"), help="folder for the PNG frames")
    demo.add_argument("--max-frames", type=int, default=12, help="at most this many frames are saved")
    demo.add_argument("--overwrite", action="store_true", help="replace an existing output folder's frames")

    run = sub.add_parser("run", help="run one system on one scenario with one seed; write the run folder")
    run.add_argument("--scenario", default="rldm2025-tabletop", help="built-in name or TOML path")
    run.add_argument("--system", default="hgrail", help="hgrail, s-gd, rnd-gd or an ablation")
    run.add_argument("--seed", type=_seed, default=0)
    run.add_argument("--epochs", type=int, default=None, help="run length (default: the scenario's)")
    run.add_argument("--out", type=Path, required=True, help="run folder to create")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config field, e.g. --set agent.experts.n_candidates=30 (repeatable)")
    run.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    _tensorboard_option(run)
    _robot_option(run)

    rep = sub.add_parser("reproduce", help="the paper's protocol: systems x seeds in parallel, then the report")
    rep.add_argument("--out", type=Path, required=True, help="experiment folder (re-run the command to resume)")
    rep.add_argument("--scenario", default="rldm2025-tabletop", help="built-in name or TOML path")
    rep.add_argument("--systems", default="hgrail,s-gd,rnd-gd", help="comma-separated systems")
    rep.add_argument("--seeds", default="0-9", help="seeds: '0-9', '0,3,7' or a count '5'")
    rep.add_argument("--epochs", type=int, default=None, help="run length (default: the scenario's)")
    rep.add_argument("--jobs", type=int, default=None, help="worker processes (default: the number of cores)")
    rep.add_argument("--quick", action="store_true", help="a first look: 3 seeds x 300 epochs")
    rep.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    rep.add_argument("--checkpoint-every", type=int, default=50, help="epochs between checkpoints (default 50)")
    rep.add_argument("--no-report", action="store_true", help="only run; `hgrail report DIR` later")
    _backend_options(rep)
    _robot_option(rep)
    res = sub.add_parser("resume", help="continue an interrupted `hgrail reproduce` or `hgrail sweep`")
    res.add_argument("out", type=Path, help="the experiment or sweep folder")
    res.add_argument("--jobs", type=int, default=None)
    res.add_argument("--checkpoint-every", type=int, default=50)
    res.add_argument("--no-report", action="store_true", help="only run; `hgrail report DIR` later")
    _backend_options(res)
    swp = sub.add_parser("sweep", help="scenarios x parameter grid x systems x seeds from a TOML file (docs/sweeps.md)")
    swp.add_argument("file", type=Path, help="the sweep file")
    swp.add_argument("--out", type=Path, required=True, help="sweep folder (re-run the command to resume)")
    swp.add_argument("--jobs", type=int, default=None, help="workers (default: the number of cores)")
    swp.add_argument("--checkpoint-every", type=int, default=50, help="epochs between checkpoints (default 50)")
    swp.add_argument("--no-report", action="store_true", help="only run; `hgrail report DIR` later")
    _backend_options(swp)
    _robot_option(swp)
    ref = sub.add_parser("compare-reference",
                         help="the icdl2022 preset (and full H-GRAIL) vs the authors' own code on icdl2022-reach")
    ref.add_argument("--out", type=Path, required=True, help="experiment folder (re-run to resume)")
    ref.add_argument("--seeds", default="3", help="seeds: a count '3', a range '0-4' or a list '0,3'")
    ref.add_argument("--epochs", type=int, default=None, help="run length (default 3000, the scenario's)")
    ref.add_argument("--systems", default="icdl2022,hgrail", help="our systems to compare (default both)")
    ref.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override (repeatable)")
    ref.add_argument("--jobs", type=int, default=None)
    ref.add_argument("--checkpoint-every", type=int, default=50)
    watch = sub.add_parser("watch", help="one line per run of a run, experiment or sweep folder, while it runs")
    watch.add_argument("out", type=Path, help="the folder given to --out of run, reproduce or sweep")
    watch.add_argument("--once", action="store_true", help="print one snapshot and exit (scripts, non-terminals)")
    watch.add_argument("--interval", type=float, default=2.0, help="seconds between refreshes (default 2)")
    report = sub.add_parser("report", help="write DIR/report/ from the run folders of an experiment")
    report.add_argument("out", type=Path, help="the experiment folder")

    scenario = sub.add_parser("scenario", help="list, show or check scenario files")
    scen = scenario.add_subparsers(dest="action", required=True, parser_class=_Parser)
    scen.add_parser("list", help="list the built-in scenarios")
    show = scen.add_parser("show", help="print the goals and the dependency graph of each phase")
    show.add_argument("name", help="built-in name or TOML path")
    check = scen.add_parser("check", help="validate a scenario file")
    check.add_argument("file", help="built-in name or TOML path")
    gen = scen.add_parser("generate", help="write a random valid scenario (SPEC §4.3)")
    gen.add_argument("--goals", type=int, required=True, help="number of goals N")
    gen.add_argument("--depth", type=int, required=True, help="length of the longest precondition chain (< N)")
    gen.add_argument("--changes", type=int, default=1, help="schedule changes K (default 1)")
    gen.add_argument("--seed", type=_seed, default=0)
    gen.add_argument("--env", default="tabletop", choices=["tabletop", "reach2d"])
    gen.add_argument("--epochs", type=int, default=None, help="run length (default 500 per phase)")
    gen.add_argument("--out", type=Path, required=True, help="TOML file to write")
    gen.add_argument("--overwrite", action="store_true")
    _add_render(sub)
    from .robot.commands import add_robot_parser

    add_robot_parser(sub)
    return parser


def _seed(text: str) -> int:
    """A ``--seed`` value: numpy's seed sequences take non-negative integers only."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return value


def _robot_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", type=Path, default=None, metavar="ROBOT.toml",
                        help="run on the UR5e cell of this robot file (hgrail/UR5eReal-v0), one run at a time")


def _add_render(sub: argparse._SubParsersAction) -> None:
    ren = sub.add_parser("render", help="pictures of the MuJoCo world (hgrail/UR5eTabletop-v0): a PNG or a GIF clip")
    ren.add_argument("--scenario", default="rldm2025-tabletop-mujoco", help="built-in name or TOML path (tabletop)")
    ren.add_argument("--out", type=Path, required=True,
                     help="PNG file to write (with --clip: a GIF and an MP4 of that name)")
    ren.add_argument("--phase", type=int, default=0, help="phase of the schedule (default 0)")
    ren.add_argument("--view", default="perspective", choices=["top", "perspective"],
                     help="top: the agent's 64x64 camera, upscaled 8x; perspective: 640x480 with the robot")
    ren.add_argument("--clip", action="store_true", help="write a GIF and an MP4 of one scripted epoch instead")
    ren.add_argument("--seed", type=_seed, default=0)


def _interrupt(signum: int, frame) -> None:
    raise KeyboardInterrupt


def _tensorboard_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tensorboard", action="store_true",
                        help="also write TensorBoard event files in each run folder (the extra hgrail[tensorboard])")


def _backend_options(parser: argparse.ArgumentParser) -> None:
    _tensorboard_option(parser)
    parser.add_argument("--backend", default="local", choices=["local", "ray"],
                        help="local: worker processes here (default); ray: tasks on a Ray cluster")
    parser.add_argument("--address", default=None,
                        help="Ray cluster address (e.g. ray://head:10001 or auto); default: start a local one")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hgrail`` program; returns the exit code."""
    args = argparse.Namespace(command="")
    previous = signal.getsignal(signal.SIGTERM)
    try:
        args = _build_parser().parse_args(argv)
        if args.command in _RESUMABLE:
            signal.signal(signal.SIGTERM, _interrupt)  # a batch scheduler's stop: as Ctrl-C, resumable
        handler = {"demo": _demo, "run": _run, "reproduce": _reproduce, "resume": _resume, "report": _report,
                   "compare-reference": _compare_reference, "scenario": _scenario, "sweep": _sweep,
                   "render": _render, "watch": _watch, "robot": _robot}[args.command]
        return handler(args)
    except SafetyStop as err:
        print(f"hgrail: {err}; the trial ended and the run is paused at its last checkpoint; check the cell, "
              f"then continue with: hgrail resume {args.out}", file=sys.stderr)
        return 3
    except (UsageError, ScenarioError, ConfigError, RuntimeError, RobotFileError) as err:
        # RuntimeError covers ExperimentError and CheckpointError: problems of the folder, not bugs
        # one line, even when the input itself held a line break (a --set key, a file name)
        message = str(err).replace("\r", "\\r").replace("\n", "\\n")
        print(f"hgrail: error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head`: stop quietly, as other Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        hint = f"; resume with: hgrail resume {args.out}" if args.command in _RESUMABLE else ""
        print(f"hgrail: interrupted{hint}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


_RESUMABLE = ("reproduce", "resume", "sweep", "compare-reference")


def _robot(args: argparse.Namespace) -> int:
    from .robot.commands import robot_command

    return robot_command(args)


# --- scenario ---------------------------------------------------------------------------------
def _scenario(args: argparse.Namespace) -> int:
    if args.action == "list":
        for name in builtin_names():
            scenario = load_scenario(name)
            print(f"{name:<20} env={scenario.env:<9} epochs={scenario.epochs:<5} {scenario.description}")
        return 0
    if args.action == "generate":
        return _generate(args)
    if args.action == "check":
        scenario = load_scenario(args.file)
        print(f"{scenario.source}: ok ({len(scenario.objects)} objects, {len(scenario.goals)} goals, "
              f"{len(scenario.phases)} phases)")
        return 0
    print(describe(load_scenario(args.name)))
    return 0


def _generate(args: argparse.Namespace) -> int:
    from .scenarios.generate import generate_scenario
    from .scenarios.schema import parse_scenario

    if args.out.exists() and not args.overwrite:
        raise UsageError(f"{args.out} exists; choose another --out or pass --overwrite")
    if args.epochs is not None and args.epochs <= args.changes:
        raise UsageError(f"--epochs must exceed --changes, got {args.epochs}")
    try:
        text = generate_scenario(args.goals, args.depth, args.changes, args.seed, args.env, args.epochs)
    except ValueError as err:
        raise UsageError(str(err)) from None
    scenario = parse_scenario(text, source=str(args.out))  # never write a file that would not load
    try:
        args.out.write_text(text)
    except OSError as err:
        raise UsageError(f"cannot write {args.out} ({err.strerror}); choose another --out") from None
    print(f"{args.out}: {len(scenario.goals)} goals, depth {args.depth}, {len(scenario.phases)} phases")
    return 0



# --- run --------------------------------------------------------------------------------------
def _positive_epochs(epochs: int | None) -> None:
    if epochs is not None and epochs <= 0:
        raise UsageError(f"--epochs must be positive, got {epochs}")


def experiment_config(args: argparse.Namespace) -> ExperimentConfig:
    """The resolved configuration of ``hgrail run`` (system preset, then ``--set`` overrides)."""
    from .experiment.reproduce import Plan

    _positive_epochs(args.epochs)
    load_scenario(args.scenario)  # validate early, with the scenario's own message
    config = Plan(args.scenario, (args.system,), (args.seed,), args.epochs or 0).configs()[0]
    return apply_overrides(config, dict(_overrides(args.set)))


def _overrides(items: list[str]) -> tuple[tuple[str, str], ...]:
    """``--set KEY=VALUE`` arguments as (key, value) pairs."""
    pairs = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. --set agent.max_trial_steps=50")
        pairs.append((key.strip(), value.strip()))
    return tuple(pairs)


def _run(args: argparse.Namespace) -> int:
    from .experiment.driver import Run, run_to_end
    from .experiment.live import LIVE_FILE, LiveLog
    from .experiment.storage import make_writable_folder, write_run
    from .experiment.tensorboard import TensorBoardLog, require_tensorboard
    from .report.run_summary import summary

    config = experiment_config(args)
    out: Path = args.out
    if args.robot is not None:
        from .robot.commands import run_on_robot

        return run_on_robot(config, out, args.robot, [(config, out)], _overrides(args.set))
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not args.overwrite:
        raise UsageError(f"{out} already holds files; choose another --out or pass --overwrite")
    run = Run(config)  # what only the env and the agent can check fails here, before anything is written
    if args.tensorboard:
        require_tensorboard()
    try:  # fail now, not after the whole run has been computed
        make_writable_folder(out)
    except OSError as err:
        raise UsageError(f"cannot write the run folder {out} ({err.strerror}); choose another --out") from None
    _note_schedule(run.scenario, config.epochs)
    _note_world_model(run.scenario, [config])
    live = sys.stderr.isatty()  # a live line on a terminal, a plain log line every 100 epochs otherwise

    def progress(p: dict) -> None:
        if args.quiet or p["epoch"] % (10 if live else 100) and p["epoch"] != p["epochs"]:
            return
        line = (f"epoch {p['epoch']:5d}/{p['epochs']}  goals {p['goals']:2d}  discovery share "
                f"{p['discovery_share']:.2f}  competence {p['competence']:.2f}")
        print(f"\r{line}" if live else line, end="" if live else "\n", file=sys.stderr, flush=True)

    observers = [LiveLog(out / LIVE_FILE, run, fresh=True), *([TensorBoardLog(out, run)] if args.tensorboard else [])]
    result = run_to_end(run, progress, observers)
    if live and not args.quiet:
        print(file=sys.stderr)
    write_run(out, config, result, run.scenario.text)
    print(summary(config, result))
    print(f"run folder: {out}/")
    return 0


# --- reproduce, resume, sweep, compare-reference, report ------------------------------------------
def _parse_seeds(text: str) -> tuple[int, ...]:
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            seeds = tuple(range(lo, hi + 1))
        elif "," in text:
            seeds = tuple(int(v) for v in text.split(","))
        else:
            seeds = tuple(range(int(text)))
    except ValueError:
        raise UsageError(f"--seeds {text!r}: write a range '0-9', a list '0,3,7' or a count '5'") from None
    if not seeds or min(seeds) < 0:
        raise UsageError(f"--seeds {text!r}: gives no valid seed (a single number is a count; "
                         "write 0-0 for seed 0 alone)")
    return seeds


def _plan(scenario: str, systems: str, seeds: tuple[int, ...], epochs: int | None, items: list[str]):
    """The plan of ``reproduce`` or ``compare-reference``, checked before anything is written."""
    from .experiment.reproduce import Plan

    _positive_epochs(epochs)
    loaded = load_scenario(scenario)  # the scenario's own message first
    plan = Plan(scenario, tuple(s.strip() for s in systems.split(",") if s.strip()), seeds, epochs or 0,
                _overrides(items))
    _note_world_model(loaded, plan.configs())  # also validates systems and overrides
    return plan


def _note_schedule(scenario: Scenario, epochs: int) -> None:
    """Say where the scenario changes go when a run is shorter or longer than the scenario (0: its own)."""
    from .experiment.driver import scaled_phase_starts

    if not epochs or epochs == scenario.epochs or len(scenario.phases) < 2:
        return
    old = ", ".join(str(p.start_epoch) for p in scenario.phases[1:])
    new = ", ".join(map(str, scaled_phase_starts(scenario, epochs)[1:]))
    what = "change moves" if len(scenario.phases) == 2 else "changes move"
    print(f"note: {epochs} epochs instead of the scenario's {scenario.epochs}: the scenario {what} "
          f"from epoch {old} to {new}", file=sys.stderr)


def _note_world_model(scenario: Scenario, configs: list[ExperimentConfig]) -> None:
    """Say which world model plans on an env whose perception hides what its moves depend on."""
    from .envs import env_class, world_model_kind

    env = env_class(scenario)
    hidden = getattr(env, "hidden_state", None)
    if not hidden:
        return
    if any(world_model_kind(c.agent.world_model, env) == "learned" for c in configs):
        print(f"note: env {scenario.env!r} does not perceive {hidden} its actions depend on, so a learned world "
              "model cannot predict its moves and the experts learn little; pass --set agent.world_model=exact "
              "(the env's own model)", file=sys.stderr)
    elif any(c.agent.world_model == "auto" for c in configs):
        print(f"note: env {scenario.env!r} does not perceive {hidden} its actions depend on: the experts plan "
              "with the env's own forward model, as the authors did there (agent.world_model=auto; =learned "
              "learns one, which cannot predict these moves)", file=sys.stderr)


def _backend(args: argparse.Namespace):
    from .experiment.backends import default_jobs, make_backend

    if args.checkpoint_every <= 0 or (args.jobs is not None and args.jobs <= 0):
        raise UsageError("--checkpoint-every and --jobs must be positive")
    tensorboard = getattr(args, "tensorboard", False)
    if tensorboard:  # a missing extra fails before any folder is written
        from .experiment.tensorboard import require_tensorboard

        require_tensorboard()
    return make_backend(getattr(args, "backend", "local"), args.jobs or default_jobs(),
                        getattr(args, "address", None), tensorboard)


def _execute(args: argparse.Namespace, plan, report: bool) -> int:
    from .experiment.reproduce import prepare_folder

    backend = _backend(args)
    prepare_folder(args.out, plan)
    _note_schedule(load_scenario(plan.scenario), plan.epochs)
    runs = f"{len(plan.systems) * len(plan.seeds)} runs ({', '.join(plan.systems)} x {len(plan.seeds)} seeds)"
    return _run_tasks(args, backend, plan.tasks(args.out), None, f"{runs} on {plan.scenario}", report)


def _run_cells(args: argparse.Namespace, backend, cells, report: bool) -> int:
    from .experiment.sweep import sweep_tasks

    tasks, labels = sweep_tasks(args.out, cells)
    return _run_tasks(args, backend, tasks, labels, f"{len(tasks)} runs in {len(cells)} cells", report)


def _run_tasks(args: argparse.Namespace, backend, tasks: list, labels: list[str] | None, what: str,
               report: bool) -> int:
    """Run ``tasks`` on ``backend``, say how many ran, then write the report (if ``report``)."""
    from .experiment.reproduce import run_tasks

    where = f"{backend.jobs} workers"
    if getattr(args, "backend", "local") == "ray":
        where = f"on Ray ({args.address or 'a local cluster'})"
    print(f"{what}, {where}; interrupt with Ctrl-C and resume with: hgrail resume {args.out}", file=sys.stderr)
    status = run_tasks(tasks, backend, args.checkpoint_every, labels)
    counts = {k: status.count(k) for k in ("ran", "resumed", "skipped")}
    print(f"runs: {counts['ran']} ran, {counts['resumed']} resumed, {counts['skipped']} already finished",
          file=sys.stderr)
    return _report(args) if report else 0


def _on_robot(args: argparse.Namespace, tasks: list) -> int:
    """``reproduce`` or ``sweep`` with ``--robot``: the runs one by one on the cell, then the report."""
    from .robot.commands import run_on_robot

    run_on_robot(tasks[0][0], args.out, args.robot, tasks)
    return 0 if args.no_report else _report(args)


def _reproduce(args: argparse.Namespace) -> int:
    seeds, epochs = _parse_seeds(args.seeds), args.epochs
    if args.quick:
        seeds, epochs = seeds[:3], epochs or 300
    plan = _plan(args.scenario, args.systems, seeds, epochs, args.set)
    if args.robot is not None:
        from .experiment.reproduce import prepare_folder

        prepare_folder(args.out, plan)
        return _on_robot(args, plan.tasks(args.out))
    return _execute(args, plan, not args.no_report)


def _resume(args: argparse.Namespace) -> int:
    from .experiment.layout import SWEEP_FILE
    from .experiment.reproduce import load_plan
    from .experiment.sweep import load_cells
    from .robot.commands import ROBOT_FILE, resume_on_robot

    if (args.out / ROBOT_FILE).exists():
        return resume_on_robot(args.out)
    if (args.out / SWEEP_FILE).exists():
        return _run_cells(args, _backend(args), load_cells(args.out), report=not args.no_report)
    return _execute(args, load_plan(args.out), not args.no_report)


def _sweep(args: argparse.Namespace) -> int:
    from .experiment.sweep import load_sweep, prepare_sweep, sweep_tasks

    sweep = load_sweep(args.file)
    backend = _backend(args)  # bad options fail before any folder is written
    cells = prepare_sweep(args.out, sweep)
    if args.robot is not None:
        return _on_robot(args, sweep_tasks(args.out, cells)[0])
    return _run_cells(args, backend, cells, report=not args.no_report)


def _compare_reference(args: argparse.Namespace) -> int:
    plan = _plan("icdl2022-reach", args.systems, _parse_seeds(args.seeds), args.epochs, args.set)
    _execute(args, plan, report=False)
    try:
        from .report.compare import compare
    except ImportError as err:
        raise UsageError(f"the comparison needs matplotlib and scipy ({err.name} missing); "
                         "install the extra: pip install 'hgrail[report]'") from None
    print(f"comparison: {compare(args.out)}")
    return 0


def _report(args: argparse.Namespace) -> int:
    try:
        from .report.build import build_report
    except ImportError as err:
        raise UsageError(f"the report needs matplotlib and scipy ({err.name} missing); "
                         "install the extra: pip install 'hgrail[report]'") from None
    from .experiment.layout import SWEEP_FILE
    from .report.sweep import build_sweep_report

    try:
        folder = (build_sweep_report if (args.out / SWEEP_FILE).exists() else build_report)(args.out)
    except FileNotFoundError as err:
        raise UsageError(str(err)) from None
    print(f"report: {folder}/report.html ({folder}/summary.md)")
    return 0


def _watch(args: argparse.Namespace) -> int:
    from .watch import watch

    if not args.interval > 0:
        raise UsageError(f"--interval must be positive, got {args.interval}")
    watch(args.out, args.once, args.interval)
    return 0


# --- render (the MuJoCo world) ------------------------------------------------------------------
def _render(args: argparse.Namespace) -> int:
    from .envs.mujoco_render import make_render_env, save_clip, save_scene

    scenario = load_scenario(args.scenario)
    if scenario.env not in ("tabletop", "mujoco") or not 0 <= args.phase < len(scenario.phases):
        raise UsageError(f"render needs a tabletop scenario and a phase in 0..{len(scenario.phases) - 1}")
    env = make_render_env(scenario, args.phase, args.seed)
    if args.clip:
        written, events, frames = save_clip(env, args.out)
        print(f"{' and '.join(map(str, written))}: {frames} steps of a scripted epoch, "
              f"events: {', '.join(events) or 'none'}")
        if len(written) == 1:
            print("note: no MP4 (imageio-ffmpeg missing): pip install 'hgrail[video]'", file=sys.stderr)
    else:
        print(f"{save_scene(env, args.out, args.view)}: {args.view} view, phase {args.phase}")
    env.close()
    return 0


# --- demo -------------------------------------------------------------------------------------
def _demo(args: argparse.Namespace) -> int:
    if args.epochs <= 0 or args.max_frames < 0:
        raise UsageError(f"--epochs must be positive and --max-frames >= 0, got {args.epochs} and {args.max_frames}")
    try:
        import PIL  # noqa: F401

        from .demo import run_demo, save_frames
    except ImportError:
        raise UsageError("saving frames needs Pillow; install the extra: pip install 'hgrail[images]'") from None
    out: Path = args.out
    if out.exists() and any(out.iterdir()) and not args.overwrite:
        raise UsageError(f"{out} already exists and is not empty; choose another --out or pass --overwrite")
    scenario = load_scenario(args.scenario)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UsageError(f"cannot create {out} ({err.strerror}); choose another --out") from None
    events, frames = run_demo(scenario, epochs=args.epochs, seed=args.seed)
    print(f"random policy on {scenario.name}: {args.epochs} epochs x 8 trials x 70 steps, seed {args.seed}")
    for e in events:
        print(f"  epoch {e.epoch:3d} trial {e.trial} step {e.step:2d}: {e.goal} ({e.description})")
    reached = sorted({e.goal for e in events})
    print(f"{len(events)} events; goals reached: {', '.join(reached) or 'none'}; "
          f"never reached: {', '.join(g.name for g in scenario.goals if g.name not in reached) or 'none'}")
    paths = save_frames(frames[: args.max_frames], out)
    print(f"saved {len(paths)} camera frames to {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
