"""``hgrail robot ...`` and the runs on a cell (``run``/``reproduce``/``sweep --robot``, ``resume``).

One cell has one arm: its runs go one after another in this process. ``DIR/robot.json`` records the
robot file and what the folder holds, so that ``hgrail resume DIR`` continues after a safety stop.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from ..config import ExperimentConfig
from ..scenarios import load_scenario
from .link import RobotError, URLink
from .robot_file import RobotFileError, init_text, load_robot

__all__ = ["add_robot_parser", "robot_command", "run_on_robot", "resume_on_robot", "ROBOT_FILE"]

ROBOT_FILE = "robot.json"


def add_robot_parser(sub) -> None:
    robot = sub.add_parser("robot", help="a UR5e cell: write its robot file, check it, or simulate one")
    act = robot.add_subparsers(dest="action", required=True, parser_class=type(sub._name_parser_map["run"]))
    sim = act.add_parser("simulate", help="a loopback UR controller, gripper and camera on 127.0.0.1, until killed")
    sim.add_argument("--scenario", default="rldm2025-tabletop", help="the table to simulate")
    sim.add_argument("--robot", type=Path, default=None, help="robot file (default: `robot init --host 127.0.0.1`)")
    sim.add_argument("--realtime", action="store_true", help="moves take distance/speed of wall time")
    sim.add_argument("--protective-stop-at", type=int, default=0, metavar="N",
                     help="inject a protective stop half-way through the N-th move (tests)")
    ini = act.add_parser("init", help="write a commented robot file")
    ini.add_argument("--host", required=True, help="the controller's address (127.0.0.1: the simulator)")
    ini.add_argument("--scenario", default="rldm2025-tabletop")
    ini.add_argument("--out", type=Path, required=True)
    ini.add_argument("--overwrite", action="store_true")
    chk = act.add_parser("check", help="connect, read the state, move a little, work the gripper, look")
    chk.add_argument("--robot", type=Path, required=True)
    chk.add_argument("--scenario", default="rldm2025-tabletop")
    cal = act.add_parser("calibrate", help="the camera's pose in the robot base frame, from the base marker")
    cal.add_argument("--robot", type=Path, required=True)
    cal.add_argument("--scenario", default="rldm2025-tabletop")
    cal.add_argument("--image", type=Path, default=None, help="use this image, not a frame of the camera")
    cal.add_argument("--overwrite", action="store_true", help="replace an existing calibration file")


def robot_command(args: argparse.Namespace) -> int:
    if args.action == "init":
        return _init(args)
    if args.action == "check":
        return check(args.robot, args.scenario)
    if args.action == "calibrate":
        return calibrate(args)
    from .simulate import simulate

    scenario = load_scenario(args.scenario)
    robot = load_robot(args.robot, scenario) if args.robot else _default_robot(scenario)
    simulate(robot, realtime=args.realtime, protective_stop_at=args.protective_stop_at)
    return 0


def _default_robot(scenario):
    import tomllib

    from .robot_file import parse_robot

    return parse_robot(tomllib.loads(init_text("127.0.0.1", scenario)), "robot init --host 127.0.0.1", scenario)


def _init(args: argparse.Namespace) -> int:
    if args.out.exists() and not args.overwrite:
        raise RobotFileError(f"{args.out} exists; choose another --out or pass --overwrite")
    text = init_text(args.host, load_scenario(args.scenario))
    try:
        args.out.write_text(text)
    except OSError as err:
        raise RobotFileError(f"cannot write {args.out} ({err.strerror}); choose another --out") from None
    where = "works with `hgrail robot simulate`" if "simulator" in text else "edit it for your cell"
    print(f"{args.out}: robot file for {args.host} ({where}); then run `hgrail robot check --robot {args.out}`")
    return 0


# --- runs on the cell -------------------------------------------------------------------------
def run_on_robot(config: ExperimentConfig, out: Path, robot_path: Path, tasks: list,
                 overrides: tuple[tuple[str, str], ...] = ()) -> int:
    """Run ``tasks`` ((config, folder) pairs) one by one on the cell; record how to resume them.

    A single ``hgrail run`` (the one task's folder is ``out``) also records its ``overrides``.
    """
    from ..experiment.reproduce import Plan, claim_folder

    load_robot(robot_path, config.scenario)  # a bad file fails before anything is written
    record: dict = {"robot": str(robot_path.resolve()), "kind": "experiment"}
    if tasks == [(config, out)]:
        plan = Plan(config.scenario, (config.system,), (config.seed,), config.epochs, overrides)
        record.update(kind="run", plan=json.loads(plan.to_json()))
    claim_folder(out, ROBOT_FILE, json.dumps(record, indent=2, sort_keys=True), "robot run")
    return _execute_all(out, record["robot"], tasks)


def resume_on_robot(out: Path) -> int:
    """``hgrail resume DIR`` for a folder of runs on a cell."""
    from ..experiment.layout import SWEEP_FILE, ExperimentError
    from ..experiment.reproduce import Plan, load_plan
    from ..experiment.sweep import load_cells, sweep_tasks

    try:
        record = json.loads((out / ROBOT_FILE).read_text())
    except (OSError, ValueError):
        raise ExperimentError(f"{out / ROBOT_FILE}: unreadable; is {out} an hgrail robot run?") from None
    if record["kind"] == "run":
        tasks = [(Plan.from_json(record["plan"]).configs()[0], out)]
    elif (out / SWEEP_FILE).exists():
        tasks = sweep_tasks(out, load_cells(out))[0]
    else:
        tasks = load_plan(out).tasks(out)
    return _execute_all(out, record["robot"], tasks)


def _execute_all(out: Path, robot: str, tasks: list) -> int:
    from ..experiment.worker import execute

    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        for config, folder in tasks:
            status = execute(config, folder, 1, robot=robot)
            print(f"{config.system} seed {config.seed} on the cell: {status} ({folder})", file=sys.stderr)
    except KeyboardInterrupt:  # the env closed the link (the arm is stopped) on the way out
        print(f"hgrail: interrupted; the arm is stopped; resume with: hgrail resume {out}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"run folder: {out}/")
    return 0


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


# --- robot calibrate --------------------------------------------------------------------------
def calibrate(args: argparse.Namespace) -> int:
    """Write the camera's pose in the base frame to the robot file's calibration file."""
    import numpy as np

    from .markers import calibrate_robot, video_source

    robot = load_robot(args.robot, args.scenario)
    if robot.simulated:
        raise RobotFileError(f"{args.robot}: camera.source = \"simulator\" needs no calibration; calibrate a cell "
                             "with a camera")
    out = robot.calibration_path
    if out.exists() and not args.overwrite:
        raise RobotFileError(f"{out} exists; pass --overwrite to replace it")
    image = _read_image(args.image) if args.image else _one_frame(video_source(robot.camera_index))
    base_cam, error, seen = calibrate_robot(robot, image)
    try:
        with open(out, "wb") as f:
            np.savez(f, base_cam=base_cam, reprojection_px=error)
    except OSError as err:
        raise RobotFileError(f"cannot write {out} ({err.strerror}); fix camera.calibration") from None
    missing = sorted(n for n, k in robot.markers.items() if k not in seen)
    print(f"{out}: camera at {_fmt(base_cam[:3, 3])} in the base frame, reprojection error {error:.2f} px; "
          f"markers not in view: {', '.join(missing) or 'none'}")
    return 0


def _read_image(path: Path):
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise RobotFileError(f"{path}: cannot read the image; give a PNG or JPEG file")
    return bgr[:, :, ::-1].copy()


def _one_frame(source):
    grab, release = source
    try:
        return grab()
    finally:
        release()


# --- robot check ------------------------------------------------------------------------------
def check(robot_path: Path, scenario: str) -> int:
    """A lab's first ten minutes: each step prints ok or one line with the fix; exit 2 at the first failure."""
    robot = load_robot(robot_path, scenario)
    steps = []

    def step(name: str, action) -> None:
        t0 = time.monotonic()
        detail = action()
        steps.append(name)
        print(f"ok    {name}{': ' + detail if detail else ''} ({time.monotonic() - t0:.1f} s)")

    state: dict = {}
    try:
        step("connect", lambda: _connect(robot, state))
        link = state["link"]
        step("pose and safety mode", lambda: f"tool at {_fmt(link.tcp())}, safety mode "
             f"{link.receive.getSafetyMode()}" + _refuse_stopped(link))
        step("small move inside the box and back", lambda: _wiggle(link))
        step("gripper open/close", lambda: _gripper(link))
        step("camera frame with markers", lambda: _look(robot))
    except (RobotError, OSError) as err:
        print(f"FAIL  {err}")
        return 2
    finally:
        if "link" in state:
            state["link"].close()
    print(f"all {len(steps)} checks passed")
    return 0


def _connect(robot, state) -> str:
    state["link"] = URLink(robot)
    return f"{robot.host} (ur_rtde, dashboard, gripper)"


def _refuse_stopped(link) -> str:
    why = link.stopped()
    if why:
        raise RobotError(f"the robot is in a {why}; clear it on the pendant and run the check again")
    return ""


def _wiggle(link) -> str:
    start = link.tcp()
    low, high = link.safety.low, link.safety.high
    inside = [min(max(v, lo + 0.02), hi - 0.02) for v, lo, hi in zip(start, low, high)]
    probe = [inside[0], inside[1], inside[2] + (0.01 if inside[2] + 0.01 < high[2] else -0.01)]
    for point in (inside, probe, inside):
        link.move(point)
    reached = link.tcp()
    err = max(abs(a - b) for a, b in zip(reached, inside))
    if err > 0.002:
        raise RobotError(f"the tool ended {err * 1000:.1f} mm from the target; check the TCP offset and payload")
    return f"to {_fmt(probe)} and back, error {err * 1000:.1f} mm"


def _gripper(link) -> str:
    link.gripper.close_fingers()
    link.gripper.open_fingers()
    return "closed and opened"


def _look(robot) -> str:
    from .link import SimCamera
    from .markers import open_camera

    camera = SimCamera(robot) if robot.simulated else open_camera(robot)
    try:
        seen = camera.objects()
        frame = camera.frame(64)
    finally:
        camera.close()
    covered = _covered(robot.scenario)
    missing = [n for n in robot.markers if seen.get(n) is None and n not in covered]
    if missing:
        raise RobotError(f"markers not found: {', '.join(missing)}; put the objects in view of the camera")
    where = "from the simulator" if robot.simulated else f"camera {robot.camera_index}"
    found = sum(p is not None for p in seen.values())
    return f"{frame.shape[1]}x{frame.shape[0]} frame, {found} of {len(seen)} objects found ({where})"


def _covered(scenario) -> set[str]:
    """Holders whose cylinder stands in them at the start: a camera cannot see their markers."""
    cylinders = [o.position for o in scenario.objects if o.kind == "cylinder"]
    return {o.name for o in scenario.objects if o.kind == "holder"
            and any((x - o.position[0]) ** 2 + (y - o.position[1]) ** 2 <= o.size ** 2 for x, y in cylinders)}


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in p) + ")"
