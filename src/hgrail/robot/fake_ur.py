"""A loopback UR controller for ``ur_rtde``'s own clients: RTDE state, the control script's register
handshake, the dashboard server and the script port, moving the tool of a :class:`~hgrail.robot.sim_world.SimWorld`.

What ``RTDEControlInterface`` needs (ur_rtde 1.6.5, measured; command numbers from the control script it
uploads): the script arrives on the script port and the program is then PLAYING (``runtime_state`` 2);
``output_int_register_0`` = 1 means ready; a command id in ``input_int_register_0`` is executed and
answered with 2 (done); the client then writes 0 and waits for 1 again. Move arguments are in
``input_double_register_0..7`` (pose, speed, acceleration), ``input_int_register_1`` = 1 for an asynchronous
move: it is answered done at once and goes on while the script takes further commands (a new move replaces
it, as the script kills its move thread). While a synchronous move runs the script is blocked: the
watchdog kicks (``kickWatchdog`` writes command 0) that arrive meanwhile change nothing.

Safety as a real controller: a protective stop (injected with ``protective_stop_at``, or a command) halts
the tool where it is and stops the program; the dashboard's ``unlock protective stop`` clears it. The RTDE
watchdog (command 35) stops the arm and pauses the program when the client writes nothing for longer
than its period.
"""

from __future__ import annotations

import contextlib
import math
import socket
import threading
import time

from .rtde_server import Registers, RTDEServer, listen, serve_forever
from .sim_world import SimWorld

__all__ = ["FakeUR", "VERSION"]

VERSION = (5, 12, 0, 0)  # the PolyScope version the fake claims; ur_rtde picks its variable lists by it

# Command ids of ur_rtde's control script (RTDEControlInterface 1.6.5).
MOVEL, PROTECTIVE_STOP, STOPL, STOPJ, WATCHDOG, STOP_SCRIPT = 3, 31, 33, 34, 35, 255
# runtime_state values (RTDE guide): stopped, playing, paused.
STOPPED, PLAYING, PAUSED = 1, 2, 4
# safety_mode values and safety_status_bits bits (RTDE guide).
NORMAL, PROTECTIVE = 1, 3
_BIT_NORMAL, _BIT_PROTECTIVE = 1 << 0, 1 << 2
# robot_status_bits: power on, program running.
_POWER_ON, _PROGRAM_RUNNING = 1 << 0, 1 << 1
_RUNNING_MODE = 7  # robot_mode RUNNING
_CYCLE = 0.002  # s: an e-Series controller's 500 Hz


class FakeUR:
    """The controller's state and behaviour, shared by every connection.

    Parameters
    ----------
    world
        The simulated table that the tool moves in.
    realtime
        Moves take ``distance / speed`` of wall time (the watchdog test needs an arm in motion); by
        default a move completes at once.
    protective_stop_at
        Inject a protective stop half-way through the n-th linear move (1-based); 0 never.
    log
        Where one-line notices go (the simulator prints them).
    """

    def __init__(self, world: SimWorld, realtime: bool = False, protective_stop_at: int = 0, log=print) -> None:
        self.world, self.realtime, self.log = world, realtime, log
        self.protective_stop_at = protective_stop_at
        self.moves = 0
        self.registers = Registers(self._on_input, self._tick)
        self.t0 = time.monotonic()
        self.executing = False
        self.motion: tuple[list[float], list[float], float, float] | None = None  # start, goal, t_start, duration
        self.blocking = False  # the running move is synchronous: the script waits for it
        self.watchdog_period = 0.0
        self.last_kick = 0.0
        self.safety = NORMAL
        self.runtime = STOPPED
        self.pose = [*world.tcp, math.pi, 0.0, 0.0]  # tool pointing down
        self.speed = [0.0] * 6
        self._publish()

    # --- servers ------------------------------------------------------------------------------
    def start(self, host: str, ports: dict[str, int]) -> list[socket.socket]:
        """Listen on every port (RTDE, dashboard, script ports); return the listening sockets."""
        rtde = RTDEServer(self.registers, VERSION, host, ports["rtde"])
        servers = [(rtde.listener, None), (listen(host, ports["dashboard"]), self._dashboard)]
        servers += [(listen(host, ports[k]), self._script) for k in ("secondary", "realtime")]
        threading.Thread(target=rtde.serve, daemon=True).start()
        for sock, handler in servers[1:]:
            threading.Thread(target=serve_forever, args=(sock, handler), daemon=True).start()
        threading.Thread(target=self._clock, daemon=True).start()
        return [s for s, _ in servers]

    def _clock(self) -> None:
        """The controller's own cycle: the arm moves and the watchdog watches with no client connected."""
        while True:
            time.sleep(_CYCLE)
            if self.motion is not None or self.watchdog_period:
                self._tick()

    # --- state published over RTDE ------------------------------------------------------------
    def _publish(self) -> None:
        v = self.registers.values
        stopped = self.safety != NORMAL
        v.update({
            "actual_TCP_pose": list(self.pose), "target_TCP_pose": list(self.pose),
            "actual_TCP_speed": list(self.speed),
            "robot_mode": _RUNNING_MODE, "safety_mode": self.safety,
            "safety_status_bits": _BIT_PROTECTIVE if stopped else _BIT_NORMAL,
            "runtime_state": self.runtime,
            "robot_status_bits": _POWER_ON | (_PROGRAM_RUNNING if self.runtime == PLAYING else 0),
            "actual_digital_input_bits": self.world.digital_inputs(),
            "actual_digital_output_bits": self.world.digital_outputs, "speed_scaling": 1.0,
            "target_speed_fraction": 1.0,
        })

    def _tick(self) -> None:
        """Called before each output package: the clock, a move in progress, the watchdog."""
        with self.registers.lock:
            now = time.monotonic()
            self.registers.values["timestamp"] = now - self.t0
            if self.motion is not None:
                self._advance(now)
            if self.watchdog_period and self.runtime == PLAYING and now - self.last_kick > self.watchdog_period:
                self._halt()
                self.runtime = PAUSED
                self.log(f"watchdog: no message from the client for {now - self.last_kick:.2f} s; arm stopped at "
                         f"{_fmt(self.pose)}, program paused")
                self._publish()

    # --- the control script -------------------------------------------------------------------
    def _on_input(self, names: set[str]) -> None:
        values = self.registers.values
        if "standard_digital_output_mask" in names:  # the IO interface's digital outputs: the button lights
            self.world.set_outputs(values["standard_digital_output_mask"], values["standard_digital_output"])
            self._publish()
        if "input_int_register_0" not in names:
            return
        self.last_kick = time.monotonic()
        if self.runtime != PLAYING or self.motion is not None and self.blocking:  # blocked in a synchronous move
            return
        cmd = values["input_int_register_0"]
        if cmd == 0:
            self.executing = False
            values["output_int_register_0"] = 1  # ready
        elif not self.executing:
            self.executing = True
            self._command(cmd)
        self._publish()

    def _command(self, cmd: int) -> None:
        values = self.registers.values
        if cmd == MOVEL:
            goal = [float(values.get(f"input_double_register_{i}", 0.0)) for i in range(6)]
            speed = float(values.get("input_double_register_6", 0.25))
            self._move(goal, speed, asynchronous=values.get("input_int_register_1") == 1)
            return
        if cmd in (STOPL, STOPJ):
            self._halt()
        elif cmd == WATCHDOG:
            frequency = float(values.get("input_double_register_0", 0.0))
            self.watchdog_period = 1.0 / frequency if frequency > 0 else 0.0
            self.log(f"watchdog set: {frequency:g} Hz")
        elif cmd == PROTECTIVE_STOP:
            self._protective_stop("requested by the client")
            return
        elif cmd == STOP_SCRIPT:
            self._halt()
            self.runtime = STOPPED
        values["output_int_register_0"] = 2  # done

    def _move(self, goal: list[float], speed: float, asynchronous: bool) -> None:
        self.moves += 1
        if not all(math.isfinite(g) for g in goal):
            self._protective_stop("non-finite target")  # a real controller refuses it too
            return
        if self.motion is not None:
            self._advance(time.monotonic())  # a move in progress is replaced from where the tool is now
        duration = math.dist(self.pose[:3], goal[:3]) / max(speed, 1e-6) if self.realtime else 0.0
        self.motion, self.blocking = (list(self.pose), goal, time.monotonic(), duration), not asynchronous
        if asynchronous:
            self.registers.values["output_int_register_0"] = 2  # done: the move goes on in its own thread
        if self.moves == self.protective_stop_at:
            self.motion = (list(self.pose), goal, time.monotonic() - duration / 2, duration)
            self._advance(time.monotonic(), fraction=0.5)
            self._protective_stop(f"injected during move {self.moves}")
            return
        if duration == 0.0:
            self._advance(time.monotonic())

    def _advance(self, now: float, fraction: float | None = None) -> None:
        start, goal, t_start, duration = self.motion  # type: ignore[misc]
        f = fraction if fraction is not None else (1.0 if duration <= 0 else min(1.0, (now - t_start) / duration))
        self.pose = [a + f * (b - a) for a, b in zip(start, goal)]
        self.world.move_tool(self.pose[:3])
        moving = 0 < f < 1 and duration > 0
        self.speed = [(b - a) / duration for a, b in zip(start, goal)] if moving else [0.0] * 6
        if f >= 1.0:
            self.motion = None
            if self.blocking:
                self.registers.values["output_int_register_0"] = 2
        self._publish()

    def _halt(self) -> None:
        self.motion, self.speed = None, [0.0] * 6

    def _protective_stop(self, why: str) -> None:
        self._halt()
        self.safety, self.runtime, self.executing = PROTECTIVE, STOPPED, False
        self.log(f"protective stop: {why}; arm stopped at {_fmt(self.pose)}")
        self._publish()

    # --- dashboard server (29999) and script ports ----------------------------------------------
    def _dashboard(self, conn: socket.socket) -> None:
        with conn, conn.makefile("rwb", buffering=0) as f, contextlib.suppress(OSError):  # a client may reset
            f.write(b"Connected: Universal Robots Dashboard Server\n")
            for raw in f:
                line = raw.decode(errors="replace").strip()
                if line == "quit":
                    f.write(b"Disconnected\n")
                    return
                f.write((self._answer(line) + "\n").encode())

    def _answer(self, line: str) -> str:
        """The dashboard commands that ur_rtde and hgrail send (UR's dashboard server manual)."""
        with self.registers.lock:
            safety = "NORMAL" if self.safety == NORMAL else "PROTECTIVE_STOP"
            fixed = {"PolyscopeVersion": "URSoftware {}.{}.{}.{} (hgrail loopback)".format(*VERSION),
                     "get serial number": "20000000000", "robotmode": "Robotmode: RUNNING",
                     "safetystatus": f"Safetystatus: {safety}", "safetymode": f"Safetymode: {safety}",
                     "running": f"Program running: {str(self.runtime == PLAYING).lower()}",
                     "is in remote control": "true", "close safety popup": "closing safety popup"}
            if line in fixed:
                return fixed[line]
            if line == "unlock protective stop":
                if self.safety == PROTECTIVE:
                    self.safety = NORMAL
                    self.log("protective stop released")
                    self._publish()
                return "Protective stop releasing"
            if line == "stop":
                self._halt()
                self.runtime = STOPPED
                self._publish()
                return "Stopped"
        return f"could not understand: '{line}'"

    def _script(self, conn: socket.socket) -> None:
        """The script ports: a program that defines ur_rtde's control loop starts running."""
        text = b""
        with conn:
            while chunk := conn.recv(65536):
                text += chunk
                if b"rtde_control()" in text and text.rstrip().endswith(b"end"):
                    self._start_program()
                    text = b""

    def _start_program(self) -> None:
        with self.registers.lock:
            if self.safety != NORMAL:
                self.log("program not started: the robot is in a protective stop")
                return
            self.runtime, self.executing, self.watchdog_period = PLAYING, False, 0.0
            self.registers.values["output_int_register_0"] = 1
            self._publish()


def _fmt(pose: list[float]) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in pose[:3]) + ")"

