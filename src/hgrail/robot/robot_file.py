"""The robot file (TOML): what only the lab knows about its UR5e cell, validated against a scenario.

Every problem is a :class:`RobotFileError` whose one-line message names the file, the key and the fix.
:func:`init_text` writes a commented file; for ``127.0.0.1`` it works with ``hgrail robot simulate`` as is.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..scenarios import Scenario, load_scenario

__all__ = ["RobotFile", "RobotFileError", "load_robot", "init_text", "SPEED_MAX", "ACCEL_MAX"]

# Hard ceilings whatever the file says (m/s, m/s^2): a learning agent on a shared table needs no more.
# ur_rtde itself accepts up to 3 m/s and 150 m/s^2 for moveL (rtde_control_interface.h).
SPEED_MAX, ACCEL_MAX = 0.5, 2.0
_SOURCES = ("camera", "simulator")
_RESETS = ("scripted", "operator")


class RobotFileError(ValueError):
    """A robot file that cannot be used."""


@dataclass(frozen=True)
class RobotFile:
    """A validated robot file."""

    source: str
    scenario: Scenario
    host: str
    tcp_offset: tuple[float, ...]
    box: tuple[tuple[float, float, float], tuple[float, float, float]]  #: safety box: (low, high) corners
    speed: float
    acceleration: float
    watchdog_hz: float
    gripper_port: int
    camera_source: str
    camera_index: int
    camera_port: int
    calibration: str
    marker_size: float
    dictionary: str
    markers: dict[str, int]
    base_marker: tuple[int, tuple[float, float, float]]
    base_marker_size: float
    intrinsics: tuple[float, ...]  #: fx, fy, cx, cy (pixels); zeros for the simulator
    distortion: tuple[float, ...]  #: k1, k2, p1, p2, k3 (OpenCV's model)
    marker_heights: dict[str, float]  #: object -> its marker's height above the table (m)
    button_inputs: dict[str, int]
    button_lights: dict[str, int]
    reset: str

    @property
    def simulated(self) -> bool:
        return self.camera_source == "simulator"

    @property
    def calibration_path(self) -> Path:
        """The calibration file, relative to the robot file's folder."""
        return Path(self.source).parent / self.calibration


class _Reader:
    def __init__(self, source: str, raw: dict[str, Any]) -> None:
        self.source, self.raw = source, raw

    def fail(self, key: str, problem: str, fix: str) -> RobotFileError:
        return RobotFileError(f"{self.source}: {key}: {problem}; {fix}")

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = None) -> Any:
        node: Any = self.raw
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                if default is None:
                    raise self.fail(key, "missing", "add it (see `hgrail robot init`)")
                return default
            node = node[part]
        if not isinstance(node, kind) or isinstance(node, bool) and kind in (int, float, (int, float)):
            raise self.fail(key, f"expected {getattr(kind, '__name__', 'a number')}, got {node!r}", "fix the value")
        return node

    def number(self, key: str, low: float, high: float, default: float | None = None) -> float:
        value = float(self.get(key, (int, float), default))
        if not (math.isfinite(value) and low < value <= high):
            raise self.fail(key, f"{value} is outside ({low}, {high}]", "use a value in that range")
        return value

    def numbers(self, key: str, n: int) -> tuple[float, ...]:
        value = self.get(key, list)
        if len(value) != n or not all(isinstance(v, int | float) and math.isfinite(v) for v in value):
            raise self.fail(key, f"expected {n} finite numbers, got {value!r}", "fix the list")
        return tuple(float(v) for v in value)

    def ids(self, key: str, names: list[str], low: int, high: int) -> dict[str, int]:
        table = self.get(key, dict)
        unknown = sorted(set(table) - set(names))
        if unknown:
            raise self.fail(f"{key}.{unknown[0]}", "no such object in the scenario", f"use one of {', '.join(names)}")
        out = {}
        for name in names:
            value = table.get(name)
            if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
                raise self.fail(f"{key}.{name}", f"expected an integer in {low}..{high}, got {value!r}", "set it")
            out[name] = value
        if len(set(out.values())) != len(out):
            raise self.fail(key, "two objects share a number", "give each its own")
        return out


def load_robot(path: str | Path, scenario: str | Scenario) -> RobotFile:
    """Read and validate a robot file for ``scenario`` (a name, path or loaded scenario)."""
    scen = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RobotFileError(f"{path}: no such robot file; write one with `hgrail robot init --host H --out {path}`") \
            from None
    except (OSError, UnicodeDecodeError) as err:
        raise RobotFileError(f"{path}: cannot read it ({err}); check the path and its permissions") from None
    except tomllib.TOMLDecodeError as err:
        raise RobotFileError(f"{path}: not valid TOML ({err}); fix the syntax") from None
    return parse_robot(raw, str(path), scen)


def parse_robot(raw: dict[str, Any], source: str, scenario: Scenario) -> RobotFile:
    r = _Reader(source, raw)
    host = r.get("host", str)
    low, high = (tuple(r.numbers(f"workspace.{axis}", 2)[k] for axis in "xyz") for k in (0, 1))
    if not all(a < b for a, b in zip(low, high)):
        raise r.fail("workspace", "each axis needs low < high", "fix the box")
    source_kind = r.get("camera.source", str)
    if source_kind not in _SOURCES:
        raise r.fail("camera.source", f"{source_kind!r} is not one of {_SOURCES}", "choose one")
    if source_kind == "simulator" and host not in ("127.0.0.1", "localhost"):
        raise r.fail("camera.source", "'simulator' works only with host 127.0.0.1", "set source = \"camera\"")
    reset = r.get("reset.mode", str)
    if reset not in _RESETS:
        raise r.fail("reset.mode", f"{reset!r} is not one of {_RESETS}", "choose one")
    names = [o.name for o in scenario.objects]
    buttons = [o.name for o in scenario.objects if o.kind == "button"]
    base = r.get("markers.base", dict)
    markers = {k: v for k, v in r.get("markers", dict).items() if k != "base"}
    camera = source_kind == "camera"  # a real camera needs its optics and the markers' heights
    marker_size = r.number("camera.marker_size", 0.0, 0.5)
    intrinsics = r.numbers("camera.intrinsics", 4) if camera else (0.0,) * 4
    distortion = r.numbers("camera.distortion", 5) if camera and "distortion" in raw["camera"] else (0.0,) * 5
    heights = _heights(r, names) if camera else dict.fromkeys(names, 0.0)
    return RobotFile(
        source=source, scenario=scenario, host=host, tcp_offset=r.numbers("tcp_offset", 6), box=(low, high),
        speed=r.number("limits.speed", 0.0, SPEED_MAX), acceleration=r.number("limits.acceleration", 0.0, ACCEL_MAX),
        watchdog_hz=r.number("limits.watchdog_hz", 0.5, 100.0),
        gripper_port=int(r.number("gripper.port", 0, 65535, 63352)), camera_source=source_kind,
        camera_index=int(r.get("camera.index", int, 0)), camera_port=int(r.number("camera.port", 0, 65535, 63400)),
        calibration=str(r.get("camera.calibration", str, "")), marker_size=marker_size,
        dictionary=_dictionary(r), base_marker_size=r.number("markers.base.size", 0.0, 1.0, marker_size),
        intrinsics=intrinsics, distortion=distortion, marker_heights=heights,
        markers=_Reader(source, {"markers": markers}).ids("markers", names, 0, 999),
        base_marker=(int(_Reader(source, {"markers": {"base": base}}).get("markers.base.id", int)),
                     _Reader(source, {"p": base.get("position")}).numbers("p", 3)),
        button_inputs=r.ids("buttons.input", buttons, 0, 7), button_lights=r.ids("buttons.light", buttons, 0, 7),
        reset=reset)


def _heights(r: _Reader, names: list[str]) -> dict[str, float]:
    table = r.get("marker_height", dict)
    missing = [n for n in names if n not in table]
    if missing:
        raise r.fail(f"marker_height.{missing[0]}", "missing", "measure the height of its marker above the table")
    return {n: r.number(f"marker_height.{n}", -0.001, 1.0) for n in names}


# OpenCV's predefined ArUco dictionaries (cv2.aruco.DICT_*, OpenCV 4.7 to 5.1)
DICTIONARIES = (*(f"DICT_{n}X{n}_{k}" for n in (4, 5, 6, 7) for k in (50, 100, 250, 1000)), "DICT_ARUCO_ORIGINAL",
                "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9", "DICT_APRILTAG_36h10", "DICT_APRILTAG_36h11",
                "DICT_ARUCO_MIP_36h12")


def _dictionary(r: _Reader) -> str:
    name = r.get("camera.dictionary", str, "DICT_4X4_50")
    if name not in DICTIONARIES:
        raise r.fail("camera.dictionary", f"{name!r} is not an ArUco dictionary", "use e.g. \"DICT_4X4_50\"")
    return name


# Heights of the markers on the objects of hgrail's MuJoCo tabletop (cap top, plate, floor, cylinder top).
MARKER_HEIGHTS = {"button": 0.03, "holder": 0.005, "box": 0.005, "cylinder": 0.085}


def init_text(host: str, scenario: Scenario) -> str:
    """A commented robot file for ``scenario``; with host 127.0.0.1 it matches ``hgrail robot simulate``."""
    ws = scenario.workspace
    simulated = host in ("127.0.0.1", "localhost")
    buttons = [o.name for o in scenario.objects if o.kind == "button"]
    lines = [
        f"# hgrail robot file for scenario {scenario.name!r} (docs/real-robot.md explains every key).",
        "# Positions in metres in the robot base frame, the frame of the scenario file.",
        f'host = "{host}"            # the UR controller (RTDE 30004, dashboard 29999, script port 30003)',
        "tcp_offset = [0.0, 0.0, 0.174, 0.0, 0.0, 0.0]   # flange to Robotiq 2F-85 fingertips (x y z rx ry rz)",
        "",
        "[workspace]   # the safety box: every target is clamped into it; start with the scenario's workspace",
        *(f"{axis} = [{ws[axis][0]}, {ws[axis][1]}]" for axis in "xyz"),
        "",
        "[limits]",
        f"speed = 0.25          # m/s of the tool, at most {SPEED_MAX}",
        f"acceleration = 1.0    # m/s^2, at most {ACCEL_MAX}",
        "watchdog_hz = 2.0     # the controller stops the arm when hgrail is silent for 1/watchdog_hz s",
        "",
        "[gripper]     # Robotiq 2F-85 with its URCap (socket server on the controller)",
        "port = 63352",
        "",
        "[camera]",
        ('source = "simulator"   # perception comes from `hgrail robot simulate`, not a camera; use "camera" '
         "on a real cell" if simulated else 'source = "camera"      # a camera looking at the table'),
        "index = 0              # OpenCV camera index",
        'calibration = "camera.npz"   # written by `hgrail robot calibrate`',
        "port = 63400           # the simulator's perception port (source = \"simulator\" only)",
        "marker_size = 0.04     # side of the black square of the printed ArUco markers, metres",
        'dictionary = "DICT_4X4_50"',
        "intrinsics = [900.0, 900.0, 640.0, 360.0]   # fx fy cx cy (pixels), from an OpenCV camera calibration",
        "distortion = [0.0, 0.0, 0.0, 0.0, 0.0]      # k1 k2 p1 p2 k3, from the same calibration",
        "",
        "[markers]     # ArUco id stuck on top of each object",
        *(f"{o.name} = {k + 1}" for k, o in enumerate(scenario.objects)),
        "# a marker lying flat on the table at a measured position, its printed top edge facing +y",
        "base = { id = 0, position = [0.0, 0.22, 0.0], size = 0.10 }",
        "",
        "[marker_height]   # height of each object's marker above the table, metres (measure yours)",
        *(f"{o.name} = {MARKER_HEIGHTS[o.kind]}" for o in scenario.objects),
        "",
        "[buttons.input]   # controller digital input wired to each button's switch",
        *(f"{b} = {k}" for k, b in enumerate(buttons)),
        "",
        "[buttons.light]   # controller digital output that lights each button",
        *(f"{b} = {k}" for k, b in enumerate(buttons)),
        "",
        "[reset]",
        'mode = "scripted"   # scripted: the arm puts the cylinders back; operator: hgrail waits for Enter',
    ]
    return "\n".join(lines) + "\n"
