"""The real-robot path without a robot: ur_rtde's own client against `hgrail robot simulate` over TCP."""

from __future__ import annotations

import json
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rtde_control")

from hgrail.envs.tabletop_v0 import TabletopEnv  # noqa: E402
from hgrail.robot.link import SafetyLayer  # noqa: E402
from hgrail.robot.robot_file import init_text, load_robot  # noqa: E402
from scripted import tabletop_do  # noqa: E402

HGRAIL = [sys.executable, "-m", "hgrail.cli"]


@pytest.fixture(scope="module")
def robot_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("robot") / "robot.toml"
    subprocess.run([*HGRAIL, "robot", "init", "--host", "127.0.0.1", "--out", str(path)], check=True,
                   capture_output=True)
    return path


class _Simulator:
    """`hgrail robot simulate` in a subprocess; its log lines are collected as they come."""

    def __init__(self, *options: str) -> None:
        self.proc = subprocess.Popen([*HGRAIL, "robot", "simulate", *options], stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "listening on 127.0.0.1"
        self.lines: queue.Queue[str] = queue.Queue()
        self.reader = threading.Thread(target=lambda: [self.lines.put(line) for line in self.proc.stdout])
        self.reader.start()

    def wait_for(self, start: str, timeout: float) -> str:
        """The first log line beginning with ``start`` (fails after ``timeout`` seconds)."""
        deadline = time.monotonic() + timeout
        while True:
            line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            if line.startswith(start):
                return line

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(5)
        self.reader.join(5)
        self.proc.stdout.close()


@pytest.fixture()
def simulate():
    """Start simulators with options; each is stopped at the end of the test."""
    started = []

    def start(*options: str) -> _Simulator:
        if started:
            started.pop().stop()  # one at a time: they listen on the same ports
        started.append(_Simulator(*options))
        return started[-1]

    yield start
    for sim in started:
        sim.stop()


@pytest.fixture()
def simulator(simulate):
    return simulate()


class _Recorder:
    """The twin, recording every action the scripted policy takes."""

    def __init__(self, env):
        self.env, self.actions = env, []

    def __getattr__(self, name):
        return getattr(self.env, name)

    def step(self, action):
        self.actions.append(np.array(action, dtype=np.float32))
        return self.env.step(action)


def _replay(twin, real, names: list[str], seed: int) -> list[str]:
    """The scripted policy on the twin, recorded; its actions replayed on both from the same reset. The
    observations must match step by step; return the events (the same on both)."""
    rec = _Recorder(twin)
    twin.reset(seed=seed)
    for name in names:
        tabletop_do(rec, name)
    twin.reset(seed=seed)
    real.reset(seed=seed)
    events: dict[str, list[str]] = {"twin": [], "real": []}
    for action in rec.actions:
        obs = {}
        for key, env in (("twin", twin), ("real", real)):
            obs[key], _, _, _, info = env.step(action)
            events[key] += info["events"]
        np.testing.assert_allclose(obs["real"]["perception"], obs["twin"]["perception"], atol=1e-9)
    assert events["real"] == events["twin"]
    return events["real"]


def test_scripted_goals_give_the_twins_events_through_ur_rtde(simulator, robot_file):
    """Every goal of rldm2025-tabletop, phase 0 (G1-G5) then phase 1 (G6), in the same order on both."""
    from hgrail.envs.ur5e_real_v0 import UR5eRealEnv

    twin = TabletopEnv("rldm2025-tabletop")
    real = UR5eRealEnv("rldm2025-tabletop", robot=str(robot_file), render_mode="rgb_array")
    try:
        phase0 = ["green_button", "orange_button", "blue_button", "red_cylinder", "square_box"]
        assert _replay(twin, real, phase0, seed=3) == ["G2", "G1", "G3", "G4", "G5"]
        # A snapshot restored on the cell: the scripted reset puts the cylinder back where the scene says.
        snap = real.get_state()
        real.reset(seed=4)
        assert real.scene.state.placed == frozenset()
        real.set_state(snap)
        assert ("red_cylinder", "square_box") in real.scene.state.placed
        assert np.allclose(real.ee, snap["ee"])
        # Phase 1: the orange button leaves the table, the round box comes; G3 needs G2, G6 needs G4.
        for env in (twin, real):
            env.set_phase(1)
        assert real.camera.objects()["orange_button"] is None
        phase1 = ["green_button", "blue_button", "red_cylinder", "round_box"]
        assert _replay(twin, real, phase1, seed=5) == ["G2", "G3", "G4", "G6"]
        obs = real.step(np.zeros(3, np.float32))[0]
        np.testing.assert_array_equal(real.render(), obs["image"])  # the camera's frame: no renderer here
    finally:
        real.close()


def test_safety_layer_clamps_and_refuses(robot_file):
    robot = load_robot(robot_file, "rldm2025-tabletop")
    layer = SafetyLayer(robot)
    low, high = np.array(robot.box[0]), np.array(robot.box[1])
    assert layer.target([10.0, -10.0, 0.1]) == [high[0], low[1], 0.1]
    assert layer.target([np.nan, 0.5, 0.1]) is None and layer.refused == 1
    assert layer.target([np.inf, 0.5, 0.1]) is None and layer.refused == 2


def test_outside_box_target_never_reaches_the_controller(simulator, robot_file):
    from hgrail.robot.link import URLink

    robot = load_robot(robot_file, "rldm2025-tabletop")
    link = URLink(robot)
    try:
        link.move([5.0, 5.0, -1.0])
        x, y, z = link.tcp()
        assert (x, y, z) == (robot.box[1][0], robot.box[1][1], robot.box[0][2])
        assert not link.move([float("nan"), 0.5, 0.1])
        assert link.tcp() == (x, y, z)
    finally:
        link.close()


@pytest.mark.parametrize("text, needle", [
    ("host = 1", "host: expected str"),
    ("not toml [", "not valid TOML"),
])
def test_bad_robot_file_is_one_line_exit_2(tmp_path, text, needle):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    out = subprocess.run([*HGRAIL, "robot", "check", "--robot", str(bad)], capture_output=True, text=True)
    assert out.returncode == 2 and needle in out.stderr and len(out.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("edit, needle", [
    (lambda t: re.sub(r"\[marker_height\][^\[]*", "", t), "marker_height: missing"),
    (lambda t: t.replace('"DICT_4X4_50"', '"DICT_9X9_1"'), "camera.dictionary"),
    (lambda t: t.replace("intrinsics = [900.0, 900.0, 640.0, 360.0]", "intrinsics = [900.0]"), "camera.intrinsics"),
])
def test_bad_camera_cell_file_is_one_line_exit_2(tmp_path, edit, needle):
    bad = tmp_path / "cell.toml"
    bad.write_text(edit(init_text("10.0.0.2", TabletopEnv("rldm2025-tabletop").scenario)))
    out = subprocess.run([*HGRAIL, "robot", "calibrate", "--robot", str(bad)], capture_output=True, text=True)
    assert out.returncode == 2 and needle in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_bad_value_in_robot_file(tmp_path, robot_file):
    bad = tmp_path / "bad.toml"
    bad.write_text(robot_file.read_text().replace("speed = 0.25", "speed = 7.0"))
    out = subprocess.run([*HGRAIL, "robot", "check", "--robot", str(bad)], capture_output=True, text=True)
    assert out.returncode == 2 and "limits.speed" in out.stderr and "Traceback" not in out.stderr


def test_unreachable_host_fails_fast(tmp_path):
    scenario_text = init_text("10.255.255.1", TabletopEnv("rldm2025-tabletop").scenario)
    path = tmp_path / "far.toml"
    path.write_text(scenario_text)
    t0 = time.monotonic()
    out = subprocess.run([*HGRAIL, "robot", "check", "--robot", str(path)], capture_output=True, text=True,
                         timeout=30)
    assert time.monotonic() - t0 < 10
    assert out.returncode == 2 and "cannot reach" in out.stdout + out.stderr


def test_nothing_listening_on_localhost_fails_fast(robot_file, tmp_path):
    t0 = time.monotonic()
    out = subprocess.run([*HGRAIL, "run", "--robot", str(robot_file), "--out", str(tmp_path / "run"), "--epochs", "1"],
                         capture_output=True, text=True, timeout=30)
    assert time.monotonic() - t0 < 10
    assert out.returncode == 2 and "cannot reach" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_a_second_link_in_the_same_process_keeps_the_watchdog_fed(simulator, robot_file):
    from hgrail.robot.link import URLink

    robot = load_robot(robot_file, "rldm2025-tabletop")
    first = URLink(robot)
    first.move([0.1, 0.5, 0.1])
    first.close()
    second = URLink(robot)
    try:
        del first  # ur_rtde's destructors used to run here, starving the new link's kicks past the watchdog
        time.sleep(1.5 / robot.watchdog_hz)  # three watchdog periods with no command but the kicks
        assert second.move([0.0, 0.5, 0.1]) and second.tcp() == (0.0, 0.5, 0.1)
    finally:
        second.close()


# A short H-GRAIL run: 20 epochs, one evaluation epoch per goal every 10 epochs (the learning defaults
# are unchanged); about 9,000 steps through ur_rtde.
SHORT_RUN = ["--epochs", "20", "--set", "eval_epochs=1", "--set", "eval_every=10", "--quiet"]


def _live_records(path: Path) -> list[dict]:
    """The epoch and evaluation lines of a live file, without their wall-clock times (a resumed run
    also has a second start line)."""
    records = [json.loads(line) for line in path.read_text().splitlines()]
    return [{k: v for k, v in r.items() if k != "time"} for r in records if r["kind"] in ("epoch", "evaluation")]


def _same_run_files(a: Path, b: Path) -> None:
    """Every file byte for byte, meta.json but for its wall time, the live file but for its times."""
    skip = ("meta.json", "robot.json", "live.jsonl")
    names = sorted(p.name for p in a.iterdir() if p.name not in skip)
    assert names == sorted(p.name for p in b.iterdir() if p.name not in skip)
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert _live_records(a / "live.jsonl") == _live_records(b / "live.jsonl")
    meta_a, meta_b = (json.loads((d / "meta.json").read_text()) for d in (a, b))
    assert meta_a.pop("wall_time_s") >= 0 and meta_b.pop("wall_time_s") >= 0
    assert meta_a == meta_b


def test_hgrail_run_on_the_cell_equals_the_twin_and_resumes_after_a_protective_stop(simulate, robot_file, tmp_path):
    twin, cell, stopped = tmp_path / "twin", tmp_path / "cell", tmp_path / "stopped"
    subprocess.run([*HGRAIL, "run", *SHORT_RUN, "--out", str(twin)], check=True, capture_output=True)
    # 20 epochs of H-GRAIL through UR5eReal-v0 and ur_rtde: the twin's files, byte for byte.
    simulate()
    subprocess.run([*HGRAIL, "run", *SHORT_RUN, "--robot", str(robot_file), "--out", str(cell)], check=True,
                   capture_output=True)
    _same_run_files(twin, cell)
    # A protective stop half-way through move 3000 (epoch 7 or so): exit 3, the checkpoint kept, told how to go on.
    sim = simulate("--protective-stop-at", "3000")
    out = subprocess.run([*HGRAIL, "run", *SHORT_RUN, "--robot", str(robot_file), "--out", str(stopped)],
                         capture_output=True, text=True)
    assert out.returncode == 3, out.stderr
    assert "protective stop" in out.stderr and f"hgrail resume {stopped}" in out.stderr
    assert "Traceback" not in out.stderr
    assert sim.wait_for("protective stop: injected during move 3000", 5)
    assert (stopped / "checkpoint.pkl").exists() and not (stopped / "meta.json").exists()
    # The operator has checked the cell: resume on the same simulator, the stop still latched.
    out = subprocess.run([*HGRAIL, "resume", str(stopped)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert sim.wait_for("protective stop released", 5)
    _same_run_files(cell, stopped)
    assert not (stopped / "checkpoint.pkl").exists()


_MOVE_AND_HANG = """
import sys
from hgrail.robot.link import URLink
from hgrail.robot.robot_file import load_robot
link = URLink(load_robot(sys.argv[1], "rldm2025-tabletop"))
link.move([-0.35, 0.5, 0.25])
print("far side", flush=True)
link.move([0.35, 0.5, 0.25])  # 0.7 m at 0.25 m/s: 2.8 s of motion, killed on the way
"""


def test_watchdog_stops_the_arm_when_hgrail_is_killed(simulate, robot_file):
    import rtde_receive

    sim = simulate("--realtime")
    client = subprocess.Popen([sys.executable, "-c", _MOVE_AND_HANG, str(robot_file)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert client.stdout.readline().strip() == "far side"
        time.sleep(0.5)  # on the way across
        client.kill()
        client.wait(5)
    finally:
        client.stdout.close()
    t_kill = time.monotonic()
    line = sim.wait_for("watchdog:", 5)
    robot = load_robot(robot_file, "rldm2025-tabletop")
    assert time.monotonic() - t_kill < 2.0 / robot.watchdog_hz + 0.5  # one period late at most, plus slack
    receive = rtde_receive.RTDEReceiveInterface("127.0.0.1", -1.0, ["actual_TCP_pose"])
    try:
        x = receive.getActualTCPPose()[0]
        time.sleep(0.5)
        assert receive.getActualTCPPose()[0] == x  # standing still
    finally:
        receive.disconnect()
    # stopped roughly where it was when the kicks ended: well short of the target
    assert -0.35 < x < 0.35 - 0.25 * 0.5 and f"({x:.3f}," in line, line


def test_ctrl_c_stops_the_arm_then_the_run(simulate, robot_file, tmp_path):
    import signal

    import rtde_receive

    sim = simulate("--realtime")
    # A shell's background job ignores SIGINT, and a child inherits that: catch it here so the run does
    # not (an exec resets a caught signal to its default), as under a terminal's Ctrl-C.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        run = subprocess.Popen([*HGRAIL, "run", *SHORT_RUN, "--robot", str(robot_file), "--out",
                                str(tmp_path / "run")], stderr=subprocess.PIPE, text=True)
    finally:
        signal.signal(signal.SIGINT, previous)
    time.sleep(3.0)  # moving in real time: the reset's travel, then the first steps
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=20)
    assert run.returncode == 130 and f"resume with: hgrail resume {tmp_path / 'run'}" in err, err
    assert "Traceback" not in err
    receive = rtde_receive.RTDEReceiveInterface("127.0.0.1", -1.0, ["actual_TCP_pose", "runtime_state"])
    try:
        pose = receive.getActualTCPPose()
        time.sleep(0.3)
        assert receive.getActualTCPPose() == pose and receive.getRuntimeState() == 1  # at rest, script stopped
    finally:
        receive.disconnect()
    with pytest.raises(queue.Empty):
        sim.wait_for("watchdog:", 0.5)  # hgrail stopped it; the watchdog had nothing to do


def test_a_controller_lost_mid_run_ends_the_run_within_seconds(simulate, robot_file, tmp_path):
    sim = simulate()
    run = subprocess.Popen([*HGRAIL, "run", *SHORT_RUN, "--robot", str(robot_file), "--out", str(tmp_path / "run")],
                           stderr=subprocess.DEVNULL)
    try:
        time.sleep(3.0)
        sim.stop()  # the cable is pulled
        t_lost = time.monotonic()
        assert run.wait(20) != 0  # ur_rtde aborts, or hgrail's STUCK timer ends a call that waits forever
        assert time.monotonic() - t_lost < 12.0
    finally:
        run.kill()
        run.wait()
