"""``hgrail robot simulate``: a fake UR5e controller, Robotiq gripper and camera on 127.0.0.1.

Ports: RTDE 30004, dashboard 29999, script ports 30002/30003 (:mod:`~hgrail.robot.fake_ur`), the Robotiq
URCap socket 63352 and, in place of a camera, the simulator's perception port (``camera.port`` of the
robot file, 63400 by default).

Robotiq URCap socket protocol (plain text, one command a line): ``SET VAR value [VAR value ...]`` is answered
``ack``; ``GET VAR`` is answered ``VAR value``. Variables used here: ACT (activate), GTO (go to), POS
(0 open .. 255 closed), SPE, FOR, STA (3 = activated), OBJ (0 moving, 1/2 object detected while opening /
closing, 3 at the requested position, no object), PRE (requested position). Source: the Robotiq 2F-85
instruction manual's register map, as exposed by the URCap's socket server.

Perception port (simulator only): ``GET OBJECTS`` -> a JSON object name -> [x, y, z] or null (hidden);
``GET FRAME`` -> the 64x64 RGB top view, hex; ``SET ABSENT a,b`` -> the operator takes these objects off
the table (a phase change); ``RESET`` -> the operator puts every object back and switches lights off.
"""

from __future__ import annotations

import json
import signal
import socket
import sys
import threading

from .fake_ur import FakeUR
from .robot_file import RobotFile
from .rtde_server import listen, serve_forever
from .sim_world import SimWorld

__all__ = ["simulate", "HOST", "PORTS"]

HOST = "127.0.0.1"
PORTS = {"rtde": 30004, "dashboard": 29999, "secondary": 30002, "realtime": 30003}


class _Gripper:
    """Robotiq 2F-85 registers behind the URCap socket, acting on the simulated table."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.reg = {"ACT": 0, "GTO": 0, "POS": 0, "PRE": 0, "SPE": 255, "FOR": 150, "STA": 0, "OBJ": 3}

    def answer(self, line: str) -> str:
        words = line.split()
        if len(words) == 2 and words[0] == "GET" and words[1] in self.reg:
            return f"{words[1]} {self.reg[words[1]]}"
        if len(words) >= 3 and words[0] == "SET" and len(words) % 2 == 1:
            pairs = dict(zip(words[1::2], words[2::2]))
            if not all(k in self.reg and v.isdigit() for k, v in pairs.items()):
                return "?"
            self.reg.update({k: int(v) for k, v in pairs.items()})
            self._act()
            return "ack"
        return "?"

    def _act(self) -> None:
        r = self.reg
        r["STA"] = 3 if r["ACT"] else 0
        if not (r["ACT"] and r["GTO"]) or r["POS"] == r["PRE"] and r["OBJ"] != 0:
            return
        r["PRE"] = r["POS"]
        if r["POS"] >= 128:  # a closing command: the fingers stop on a cylinder or close fully
            r["OBJ"] = 2 if self.world.close_gripper() else 3
        else:
            self.world.open_gripper()
            r["OBJ"] = 3


def _line_server(answer):
    def handle(conn: socket.socket) -> None:
        with conn, conn.makefile("rwb") as f:
            for raw in f:
                f.write((answer(raw.decode(errors="replace").strip()) + "\n").encode())
                f.flush()
    return handle


def _perception(world: SimWorld):
    def answer(line: str) -> str:
        if line == "GET OBJECTS":
            return json.dumps(world.positions())
        if line == "GET FRAME":
            return world.frame().tobytes().hex()
        if line.startswith("SET ABSENT"):
            names = frozenset(n for n in line[len("SET ABSENT"):].strip().split(",") if n)
            world.absent = names & {o.name for o in world.scenario.objects}
            return "ack"
        if line == "RESET":
            world.reset()
            world.digital_outputs = 0
            return "ack"
        return "?"
    return answer


def simulate(robot: RobotFile, realtime: bool = False, protective_stop_at: int = 0) -> None:
    """Serve until killed; print ``listening on 127.0.0.1`` once every port accepts connections."""
    world = SimWorld(robot.scenario, robot.button_inputs, robot.button_lights)

    def log(message: str) -> None:
        print(message, flush=True)

    controller = FakeUR(world, realtime=realtime, protective_stop_at=protective_stop_at, log=log)
    try:
        controller.start(HOST, PORTS)
        gripper = listen(HOST, robot.gripper_port)
        camera = listen(HOST, robot.camera_port)
    except OSError as err:
        raise RuntimeError(f"cannot listen on {HOST} ({err.strerror}); is another simulator running? "
                           "stop it first") from None
    threading.Thread(target=serve_forever, args=(gripper, _line_server(_Gripper(world).answer)), daemon=True).start()
    threading.Thread(target=serve_forever, args=(camera, _line_server(_perception(world))), daemon=True).start()
    print(f"listening on {HOST}", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    threading.Event().wait()
