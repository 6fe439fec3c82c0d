"""The link to the cell: ``ur_rtde`` for motion, state and digital IO, the Robotiq URCap socket for the
gripper, a camera (or the simulator's perception port), and the safety layer in front of every move.

Motion goes through ``RTDEControlInterface.moveL`` (its control script and register handshake, which
``hgrail robot simulate`` answers faithfully), state through ``RTDEReceiveInterface``, the button lights
through ``RTDEIOInterface``. A daemon thread kicks the controller's RTDE watchdog: when hgrail dies or
hangs, the controller stops the arm. Moves are asynchronous and waited for here, so that the kicks go on
while the arm travels (a synchronous ``moveL`` blocks the script, and a long reset travel would outlast
the watchdog). Every control call holds one lock: ur_rtde's command handshake is not thread-safe, and a
kick written between a command and its "done" makes the client miss the "done". A controller that
vanishes while ur_rtde waits for its answer would keep the process waiting for minutes (ur_rtde's
execution timeout), holding the GIL: no Python code can run meanwhile, so a C-level timer
(``faulthandler``) ends the process after ``STUCK`` seconds; the controller's watchdog has stopped the
arm, the last checkpoint is intact, and ``hgrail resume`` goes on.
"""

from __future__ import annotations

import contextlib
import faulthandler
import json
import logging
import math
import socket
import threading
import time

import numpy as np

from .robot_file import RobotFile

__all__ = ["RobotError", "SafetyStop", "SafetyLayer", "URLink", "probe", "TOOL_DOWN"]

log = logging.getLogger("hgrail.robot")
TOOL_DOWN = (math.pi, 0.0, 0.0)  # tool z axis pointing at the table (rotation vector)
CONNECT_TIMEOUT = 2.0  # s per port: an unreachable host fails in seconds, not after minutes of retries
ARRIVED = 5e-4  # m: a move is over when the tool is this close to the target and at rest
STUCK = 10.0  # s: a control call that has not returned by then waits for a controller that is gone
_RECEIVE = ["timestamp", "actual_TCP_pose", "actual_TCP_speed", "actual_digital_input_bits",
            "actual_digital_output_bits", "safety_mode", "safety_status_bits", "runtime_state", "robot_status_bits",
            "robot_mode"]


class RobotError(RuntimeError):
    """The cell cannot be used (one-line message with the fix)."""


class SafetyStop(RobotError):
    """A protective or emergency stop ended the trial."""


class SafetyLayer:
    """Every target goes through :meth:`target`: refused when not finite, clamped into the box."""

    def __init__(self, robot: RobotFile) -> None:
        self.low, self.high = np.array(robot.box[0]), np.array(robot.box[1])
        self.speed, self.acceleration = robot.speed, robot.acceleration
        self.refused = 0

    def target(self, xyz) -> list[float] | None:
        p = np.asarray(xyz, dtype=np.float64)
        if p.shape != (3,) or not np.isfinite(p).all():
            self.refused += 1
            log.warning("safety: refused a non-finite target %r; the arm stays where it is", xyz)
            return None
        return np.clip(p, self.low, self.high).tolist()


def probe(host: str, port: int, what: str, fix: str) -> None:
    """Fail in at most CONNECT_TIMEOUT seconds when nothing answers on ``host:port``."""
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as err:
        reason = "timed out" if isinstance(err, TimeoutError) else (err.strerror or str(err))
        raise RobotError(f"cannot reach the {what} at {host}:{port} ({reason}); {fix}") from None


class _LineClient:
    """A plain-text request/answer socket (Robotiq URCap, the simulator's perception port)."""

    def __init__(self, host: str, port: int, what: str, fix: str) -> None:
        probe(host, port, what, fix)
        self.sock = socket.create_connection((host, port), timeout=5.0)
        self.file = self.sock.makefile("rwb")
        self.what = what

    def ask(self, line: str) -> str:
        try:
            self.file.write(line.encode() + b"\n")
            self.file.flush()
            return self.file.readline().decode().strip()
        except OSError as err:
            raise RobotError(f"lost the {self.what} ({err}); check it and resume") from None

    def close(self) -> None:
        self.file.close()
        self.sock.close()


class Gripper(_LineClient):
    """Robotiq 2F-85 through its URCap socket: activate, open, close; "object detected" is OBJ 1 or 2."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__(host, port, "Robotiq gripper socket",
                         "install and start the Robotiq URCap on the controller, or fix gripper.port")
        if self.ask("GET ACT") != "ACT 1":
            self.ask("SET ACT 1")
            self._wait("STA", lambda v: v == 3, "activation")
        self.ask("SET SPE 255 FOR 100")

    def close_fingers(self) -> bool:
        self.ask("SET POS 255 GTO 1")
        return self._wait("OBJ", lambda v: v != 0, "closing") in (1, 2)

    def holding(self) -> bool:
        """The fingers are closed on an object (OBJ 2: stopped by an object while closing)."""
        return self.ask("GET OBJ") == "OBJ 2"

    def open_fingers(self) -> None:
        self.ask("SET POS 0 GTO 1")
        self._wait("OBJ", lambda v: v != 0, "opening")

    def _wait(self, var: str, done, what: str, timeout: float = 5.0) -> int:
        deadline = time.monotonic() + timeout
        while True:
            words = self.ask(f"GET {var}").split()
            value = int(words[1]) if len(words) == 2 and words[1].isdigit() else -1
            if done(value):
                return value
            if time.monotonic() > deadline:
                raise RobotError(f"the gripper did not finish {what} in {timeout:g} s; check it and resume")
            time.sleep(0.01)


class URLink:
    """An open connection to the cell; :meth:`move` is the only way motion is commanded."""

    def __init__(self, robot: RobotFile) -> None:
        import dashboard_client
        import rtde_control
        import rtde_io
        import rtde_receive

        self.robot = robot
        self.safety = SafetyLayer(robot)
        host = robot.host
        fix = f"check host = \"{host}\" in {robot.source}, the cable, and that the robot is on (or run " \
              "`hgrail robot simulate` for 127.0.0.1)"
        for port, what in ((30004, "RTDE interface"), (29999, "dashboard server"), (30003, "script port")):
            probe(host, port, f"UR controller's {what}", fix)
        try:
            self._connect(host, fix, dashboard_client, rtde_control, rtde_io, rtde_receive)
        except RuntimeError as err:  # ur_rtde's own errors: something answers, but not a UR controller
            if isinstance(err, RobotError):
                raise
            raise RobotError(f"cannot reach the UR controller at {host} ({err}); {fix}") from None

    def _connect(self, host: str, fix: str, dashboard_client, rtde_control, rtde_io, rtde_receive) -> None:
        robot = self.robot
        self.dashboard = dashboard_client.DashboardClient(host)
        self.dashboard.connect()
        self.receive = rtde_receive.RTDEReceiveInterface(host, -1.0, _RECEIVE)
        if not self.receive.isConnected():
            raise RobotError(f"the controller at {host} sends no RTDE data; {fix}")
        self.release_protective_stop()
        self.control = rtde_control.RTDEControlInterface(host)
        self.io = rtde_io.RTDEIOInterface(host)
        self.control.setTcp(list(robot.tcp_offset))
        self.gripper = Gripper(host, robot.gripper_port)
        self._lock, self._stop = threading.Lock(), threading.Event()
        self.control.setWatchdog(robot.watchdog_hz)
        self._kicker = threading.Thread(target=self._kick, daemon=True)
        self._kicker.start()

    # --- state --------------------------------------------------------------------------------
    def fresh(self) -> None:
        """Wait for two new RTDE packages, so what is read next was measured after the last command."""
        for _ in range(2):
            ts = self.receive.getTimestamp()
            deadline = time.monotonic() + 1.0
            while self.receive.getTimestamp() == ts:
                if time.monotonic() > deadline:
                    raise RobotError("the controller stopped streaming RTDE data; check it and resume")
                time.sleep(0.0005)

    def tcp(self) -> tuple[float, float, float]:
        x, y, z = self.receive.getActualTCPPose()[:3]
        return float(x), float(y), float(z)

    def inputs(self) -> int:
        return int(self.receive.getActualDigitalInputBits())

    def stopped(self) -> str:
        """'' or what stops the robot: a protective or an emergency stop."""
        if self.receive.isEmergencyStopped():
            return "emergency stop"
        if self.receive.isProtectiveStopped():
            return "protective stop"
        return ""

    # --- commands -----------------------------------------------------------------------------
    def move(self, xyz) -> bool:
        """Move the tool (pointing down) to ``xyz`` through the safety layer; False when refused.

        A protective or emergency stop during the move raises :class:`SafetyStop`.
        """
        target = self.safety.target(xyz)
        if target is None:
            return False
        start = self.tcp()
        with self._control() as control:
            ok = control.moveL([*target, *TOOL_DOWN], self.safety.speed, self.safety.acceleration, True)
        if not ok:
            self._raise_stop("the controller refused the move")
        self._wait_until_at(target, math.dist(start, target))
        return True

    def _wait_until_at(self, target: list[float], distance: float) -> None:
        """Poll the controller until the tool rests at ``target``; a stop on the way raises SafetyStop."""
        speed, accel = self.safety.speed, self.safety.acceleration
        deadline = time.monotonic() + 2.0 * (distance / speed + speed / accel) + 1.0  # twice a trapezoid, + 1 s
        if distance < ARRIVED:
            self.fresh()  # a package from before the move would look like one from after it
        while True:
            if self.stopped():
                self._raise_stop("")
            at_rest = max(abs(v) for v in self.receive.getActualTCPSpeed()[:3]) < 1e-3
            if at_rest and math.dist(self.tcp(), target) < ARRIVED:
                return
            time.sleep(0.0002)
            if time.monotonic() > deadline:
                self.stop()
                raise RobotError(f"the tool did not reach {_xyz(target)} in time (it is at {_xyz(self.tcp())}); "
                                 "check the payload, the speed slider and the safety limits, then resume")

    def _raise_stop(self, fallback: str) -> None:
        why = self.stopped()
        if not why:  # a refused move can come back before the RTDE package that shows the stop behind it
            self.fresh()
            why = self.stopped() or fallback
        raise SafetyStop(f"{why} at tool position {_xyz(self.tcp())}")

    def set_lights(self, outputs: dict[int, bool]) -> None:
        """Set digital outputs; return once the controller reports them (a light is then really on)."""
        for output, on in outputs.items():
            if bool(self.outputs() >> output & 1) != on:
                self.io.setStandardDigitalOut(output, on)
        deadline = time.monotonic() + 1.0
        while any(bool(self.outputs() >> k & 1) != on for k, on in outputs.items()):
            if time.monotonic() > deadline:
                raise RobotError("the controller did not switch the button lights in 1 s; check the wiring "
                                 "and buttons.light in the robot file")
            time.sleep(0.0005)

    def outputs(self) -> int:
        return int(self.receive.getActualDigitalOutputBits())

    def release_protective_stop(self) -> None:
        """A protective stop left from the last session is released (the operator has checked the cell)."""
        if self.receive.isEmergencyStopped():
            raise SafetyStop("the robot is in an emergency stop; release the button, reset it on the pendant, "
                             "then resume")
        if self.receive.isProtectiveStopped():
            self.dashboard.unlockProtectiveStop()
            time.sleep(0.1)

    def stop(self) -> None:
        """Stop the arm now (Ctrl-C, end of a run)."""
        with self._control() as control, contextlib.suppress(RuntimeError):
            if control.isConnected():  # with a lost connection ur_rtde would wait minutes for an answer
                control.stopL(2.0)

    def close(self) -> None:
        """Stop the arm, then the control script, then every connection; safe to call twice."""
        if self._stop.is_set():
            return
        self.stop()
        self._stop.set()
        self._kicker.join()
        closings = [self.control.stopScript] if self.control.isConnected() else []
        for closing in (*closings, self.gripper.close, self.dashboard.disconnect):
            with contextlib.suppress(RuntimeError, OSError):
                closing()
        # ur_rtde's destructors disconnect (each sleeping 0.5 s, holding the GIL): run them now, not whenever
        # this object is collected (a later link's watchdog thread would be starved meanwhile)
        del self.control, self.receive, self.io, self.dashboard

    def _kick(self) -> None:
        period = 0.25 / self.robot.watchdog_hz
        while not self._stop.wait(period):
            with self._control() as control:
                try:
                    control.kickWatchdog()
                except RuntimeError:
                    return

    @contextlib.contextmanager
    def _control(self):
        """The control interface, for one call at a time, under the STUCK timer."""
        with self._lock:
            faulthandler.dump_traceback_later(STUCK, exit=True)
            try:
                yield self.control
            finally:
                faulthandler.cancel_dump_traceback_later()


class SimCamera(_LineClient):
    """Perception from ``hgrail robot simulate`` (robot files with ``camera.source = "simulator"``)."""

    def __init__(self, robot: RobotFile) -> None:
        super().__init__(robot.host, robot.camera_port, "simulator's perception port",
                         "start `hgrail robot simulate`, or set camera.source = \"camera\"")

    def objects(self) -> dict[str, tuple[float, float, float] | None]:
        return {k: None if v is None else tuple(v) for k, v in json.loads(self.ask("GET OBJECTS")).items()}

    def frame(self, size: int) -> np.ndarray:
        frame = np.frombuffer(bytes.fromhex(self.ask("GET FRAME")), dtype=np.uint8)
        side = int(round(math.sqrt(frame.size / 3)))
        frame = frame.reshape(side, side, 3)
        return frame if side == size else downsample(frame, size)

    def operator(self, line: str) -> None:
        """What an operator does by hand on a real cell (take objects off, put them back)."""
        self.ask(line)


def downsample(image: np.ndarray, size: int) -> np.ndarray:
    """Area average down to ``size`` x ``size`` (a centred square crop first)."""
    h, w = image.shape[:2]
    side = min(h, w) // size * size
    y0, x0 = (h - side) // 2, (w - side) // 2
    crop = image[y0:y0 + side, x0:x0 + side].astype(np.float64)
    k = side // size
    return crop.reshape(size, k, size, k, 3).mean(axis=(1, 3)).round().astype(np.uint8)


def _xyz(p) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in p) + ")"
