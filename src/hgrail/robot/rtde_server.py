"""The controller side of Universal Robots' RTDE protocol (TCP 30004), enough for the ``ur_rtde`` client.

Framing and package types from UR's "Real-Time Data Exchange (RTDE) Guide" (protocol version 2): every
package is a big-endian uint16 size (header included), a uint8 type, then the payload. Types: ``V``
request protocol version, ``v`` controller version, ``O``/``I`` set up an output/input recipe, ``S``
start, ``P`` pause, ``U`` a data package, ``M`` a text message. What ``ur_rtde`` 1.6.5 asks for (and that
it numbers its input recipes 1..N in setup order, whatever id comes back) was measured against the client
(docs/real-robot.md, "the loopback controller").

The server knows no robot: each session reads outputs from, and writes inputs to, a :class:`Registers`
object that the fake controller (:mod:`hgrail.robot.fake_ur`) owns.
"""

from __future__ import annotations

import re
import socket
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["Registers", "RTDEServer", "variable_type", "serve_forever"]

# RTDE data types: struct format of one value (big-endian).
_FORMATS = {"BOOL": "?", "UINT8": "B", "UINT32": "I", "UINT64": "Q", "INT32": "i", "DOUBLE": "d",
            "VECTOR3D": "3d", "VECTOR6D": "6d", "VECTOR6INT32": "6i", "VECTOR6UINT32": "6I"}

# Variable -> type, from the RTDE guide's tables of controller outputs and inputs (the ones ur_rtde uses).
_VECTOR6D = ("target_q target_qd target_qdd target_current target_moment actual_q actual_qd actual_current "
             "joint_control_output actual_TCP_pose actual_TCP_speed actual_TCP_force target_TCP_pose "
             "target_TCP_speed joint_temperatures actual_joint_voltage ft_raw_wrench payload_inertia "
             "external_force_torque actual_current_as_torque").split()
_FIXED = {
    **dict.fromkeys(_VECTOR6D, "VECTOR6D"),
    **dict.fromkeys("actual_tool_accelerometer payload_cog elbow_position elbow_velocity".split(), "VECTOR3D"),
    **dict.fromkeys("actual_digital_input_bits actual_digital_output_bits".split(), "UINT64"),
    **dict.fromkeys("robot_mode safety_mode tool_mode".split(), "INT32"),
    **dict.fromkeys("runtime_state robot_status_bits safety_status_bits analog_io_types tool_analog_input_types "
                    "speed_slider_mask output_bit_registers0_to_31 output_bit_registers32_to_63 "
                    "input_bit_registers0_to_31 input_bit_registers32_to_63".split(), "UINT32"),
    "joint_mode": "VECTOR6INT32",
    **dict.fromkeys("standard_digital_output_mask standard_digital_output configurable_digital_output_mask "
                    "configurable_digital_output tool_digital_output_mask tool_digital_output "
                    "standard_analog_output_mask standard_analog_output_type tool_output_voltage "
                    "tool_digital_output0_mode tool_digital_output1_mode".split(), "UINT8"),
}
_PATTERNS = [(re.compile(r"(in|out)put_int_register_\d+$"), "INT32"),
             (re.compile(r"(in|out)put_double_register_\d+$"), "DOUBLE"),
             (re.compile(r"(in|out)put_bit_register_\d+$"), "BOOL")]
_DOUBLE_WORDS = ("timestamp", "time", "scaling", "fraction", "momentum", "voltage", "current", "analog", "payload",
                 "temperature")


def variable_type(name: str) -> str | None:
    """The RTDE type of a variable, or None (the controller then answers NOT_FOUND)."""
    if name in _FIXED:
        return _FIXED[name]
    for pattern, kind in _PATTERNS:
        if pattern.match(name):
            return kind
    if any(w in name for w in _DOUBLE_WORDS):
        return "DOUBLE"
    return None


class Registers:
    """The controller's variables as one dict; sessions read outputs from it and write inputs into it.

    ``on_input`` is called (under the lock) with the names that a data package wrote, so the controller
    reacts to a command at once; ``refresh`` before each output package (the controller's clock). Every
    session's ``wake`` event in ``listeners`` is set after an input: its next output package goes out at
    once instead of a period later (a loopback controller may answer faster than a real one; the client
    cannot tell, and a step costs a fraction of the 2 ms RTDE period instead of several periods).
    """

    def __init__(self, on_input: Callable[[set[str]], None], refresh: Callable[[], None]) -> None:
        self.values: dict[str, Any] = {}
        self.lock = threading.RLock()
        self.on_input, self.refresh = on_input, refresh
        self.listeners: set[threading.Event] = set()

    def get(self, name: str, kind: str) -> Any:
        value = self.values.get(name)
        if value is None:
            n = len(_FORMATS[kind]) > 1 and int(_FORMATS[kind][0])
            return [0] * n if n else 0
        return value

    def write(self, values: dict[str, Any]) -> None:
        with self.lock:
            self.values.update(values)
            self.on_input(set(values))
            for wake in self.listeners:
                wake.set()


def _pack(kind: int, payload: bytes) -> bytes:
    return struct.pack(">HB", 3 + len(payload), kind) + payload


def _fmt(types: list[str]) -> str:
    return ">" + "".join(_FORMATS[t] for t in types)


class _Session:
    """One client connection: its recipes, and the stream of output packages once started."""

    def __init__(self, conn: socket.socket, registers: Registers, version: tuple[int, int, int, int]) -> None:
        self.conn, self.registers, self.version = conn, registers, version
        self.inputs: dict[int, tuple[list[str], str]] = {}
        self.output: tuple[list[str], list[str], str] | None = None
        self.period = 0.002
        self.streaming, self.wake = threading.Event(), threading.Event()
        self.closed = False
        self.send_lock = threading.Lock()

    def send(self, kind: str, payload: bytes) -> None:
        with self.send_lock:
            self.conn.sendall(_pack(ord(kind), payload))

    def serve(self) -> None:
        threading.Thread(target=self._stream, daemon=True).start()
        try:
            while True:
                head = _recv_exact(self.conn, 3)
                size, kind = struct.unpack(">HB", head)
                self._handle(chr(kind), _recv_exact(self.conn, size - 3))
        except (ConnectionError, OSError):
            pass
        finally:
            self.closed = True
            self.streaming.set()
            self.conn.close()

    def _handle(self, kind: str, body: bytes) -> None:
        if kind == "V":
            self.send("V", b"\x01")  # protocol version 2 accepted
        elif kind == "v":
            self.send("v", struct.pack(">IIII", *self.version))
        elif kind == "O":
            (frequency,) = struct.unpack(">d", body[:8])
            self.period = 1.0 / max(frequency, 1.0)
            names = [n for n in body[8:].decode().split(",") if n]  # ur_rtde ends the list with a comma
            types = [variable_type(n) or "NOT_FOUND" for n in names]
            if "NOT_FOUND" not in types:
                self.output = (names, types, _fmt(types))
            self.send("O", b"\x01" + ",".join(types).encode())
        elif kind == "I":
            names = [n for n in body.decode().split(",") if n]
            types = [variable_type(n) or "NOT_FOUND" for n in names]
            recipe = len(self.inputs) + 1
            if "NOT_FOUND" not in types:
                self.inputs[recipe] = (names, _fmt(types))
            self.send("I", bytes([recipe]) + ",".join(types).encode())
        elif kind == "S":
            self.send("S", b"\x01")
            self.streaming.set()
        elif kind == "P":
            self.streaming.clear()
            self.send("P", b"\x01")
        elif kind == "U" and body and body[0] in self.inputs:
            names, fmt = self.inputs[body[0]]
            values = struct.unpack(fmt, body[1:])
            self.registers.write(dict(zip(names, _group(values, fmt))))

    def _stream(self) -> None:
        """Output packages at the recipe's frequency (and after each input), while the session is started."""
        with self.registers.lock:
            self.registers.listeners.add(self.wake)
        try:
            while not self.closed:
                self.streaming.wait()
                if self.closed or self.output is None:
                    time.sleep(0.01)
                    continue
                self.wake.clear()  # before reading: an input from now on gets a package of its own
                self._send_state(*self.output)
                self.wake.wait(self.period)
        except OSError:
            pass
        finally:
            with self.registers.lock:
                self.registers.listeners.discard(self.wake)

    def _send_state(self, names: list[str], types: list[str], fmt: str) -> None:
        self.registers.refresh()
        with self.registers.lock:
            values = [self.registers.get(n, t) for n, t in zip(names, types)]
        flat = [v for value in values for v in (value if isinstance(value, list | tuple) else (value,))]
        self.send("U", b"\x01" + struct.pack(fmt, *flat))


def _group(values: tuple[Any, ...], fmt: str) -> list[Any]:
    """Flat unpacked values back into one item per variable (vectors as lists)."""
    out, i = [], 0
    for count, _ in re.findall(r"(\d*)([?BIQidI])", fmt[1:]):
        n = int(count or 1)
        out.append(list(values[i:i + n]) if count else values[i])
        i += n
    return out


def _recv_exact(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed")
        data += chunk
    return data


class RTDEServer:
    """Accepts RTDE sessions on ``host:port``; each one in its own thread."""

    def __init__(self, registers: Registers, version: tuple[int, int, int, int], host: str, port: int) -> None:
        self.registers, self.version = registers, version
        self.listener = listen(host, port)

    def serve(self) -> None:
        serve_forever(self.listener, lambda conn: _Session(conn, self.registers, self.version).serve())


def listen(host: str, port: int) -> socket.socket:
    """A listening TCP socket (address reuse on, so a restarted simulator binds at once)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(8)
    return sock


def serve_forever(listener: socket.socket, handle: Callable[[socket.socket], None]) -> None:
    """Accept connections and run ``handle(conn)`` for each in a daemon thread."""
    while True:
        conn, _ = listener.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        threading.Thread(target=handle, args=(conn,), daemon=True).start()
