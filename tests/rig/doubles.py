"""Test doubles of the real rig's devices: the xArm SDK's client class and an Inspire RH56 on a
loopback Modbus server (pymodbus's simulator device with an action that emulates the hand).

FakeXArmAPI stands in for `xarm.wrapper.XArmAPI(ip, is_radian=True)`: it records every call with
the (injected) clock's time, keeps mode and state as the controller does (servo targets only in
mode 1 after set_state(0); a target outside a joint's range sets controller error 23 and stops),
follows each target exactly, and can raise a controller error after the k-th servo target (the
report stream then shows it, as a collision or e-stop would). It cannot emulate the arm's
dynamics, its real timing, or the controller's own trajectory filtering.

InspireEmulator serves the RH56's registers on 127.0.0.1: each read of ANGLE_ACT advances the
fingers one step towards their targets (speed-scaled), a finger meeting an emulated object stops
there with FORCE_ACT at its force limit and status 3 (force reached), and fault bits can be set
per DoF (status 7, the DoF stops moving) and cleared through CLEAR_ERROR. It cannot emulate the
real hand's timing, its force sensing noise or the linkage.
"""

from __future__ import annotations

import asyncio
import socket
import threading

import numpy as np

from zerodex.rig.drivers.hand_inspire import (
    REG_ANGLE_ACT,
    REG_ANGLE_SET,
    REG_CLEAR_ERROR,
    REG_ERROR,
    REG_FORCE_ACT,
    REG_FORCE_SET,
    REG_SPEED_SET,
    REG_STATUS,
)
from zerodex.robot import ARM_JOINT_LIMITS_RAD, HOME_QPOS_ARM

API_NOT_READY = 9  # the SDK's code for "not ready to move" (wrong mode or state)
API_HAS_ERROR = 1  # the SDK's code for "the controller has an uncleared error"


class FakeXArmAPI:
    def __init__(self, ip: str, is_radian: bool = False, *, clock=lambda: 0.0, connected: bool = True,
                 q0=HOME_QPOS_ARM, error_code: int = 0, fault_after_servo: tuple[int, int] | None = None,
                 drift_after_servo: tuple[int, float] | None = None) -> None:
        assert is_radian, "the driver must ask for radians"
        self.ip = ip
        self.clock = clock
        self.connected = connected
        self.error_code = error_code
        self.warn_code = 0
        self.mode = 0
        self.state = 3  # not ready until set_state(0)
        self.q = np.array(q0, dtype=np.float64)
        self.calls: list[tuple[float, str, tuple, dict]] = []
        self.servo_times: list[float] = []
        self.servo_targets: list[list[float]] = []
        self.fault_after_servo = fault_after_servo
        self.drift_after_servo = drift_after_servo
        self.limits = np.asarray(ARM_JOINT_LIMITS_RAD)

    @property
    def angles(self) -> list[float]:
        return self.q.tolist()

    def _rec(self, name: str, *args, **kwargs) -> None:
        self.calls.append((self.clock(), name, args, kwargs))

    def names(self) -> list[str]:
        return [c[1] for c in self.calls]

    def _stop_with(self, code: int) -> int:
        self.error_code = code
        self.state = 4
        return API_HAS_ERROR

    def motion_enable(self, enable=True, servo_id=None):
        self._rec("motion_enable", enable=enable)
        return API_HAS_ERROR if self.error_code else 0

    def set_mode(self, mode=0, detection_param=0):
        self._rec("set_mode", mode)
        self.mode = mode
        self.state = 3
        return 0

    def set_state(self, state=0):
        self._rec("set_state", state)
        if state == 0:
            if self.error_code:
                return API_HAS_ERROR
            self.state = 0
        else:
            self.state = state
        return 0

    def set_collision_sensitivity(self, value, wait=True):
        self._rec("set_collision_sensitivity", value)
        return 0

    def set_self_collision_detection(self, on_off):
        self._rec("set_self_collision_detection", on_off)
        return 0

    def set_reduced_tcp_boundary(self, boundary):
        self._rec("set_reduced_tcp_boundary", list(boundary))
        return 0

    def set_fence_mode(self, on):
        self._rec("set_fence_mode", on)
        return 0

    def set_reduced_max_joint_speed(self, speed, is_radian=None):
        self._rec("set_reduced_max_joint_speed", speed, is_radian=is_radian)
        return 0

    def set_reduced_mode(self, on):
        self._rec("set_reduced_mode", on)
        return 0

    def get_servo_angle(self, servo_id=None, is_radian=None, is_real=False):
        self._rec("get_servo_angle")
        return 0, self.q.tolist()

    def _in_limits(self, q: np.ndarray) -> bool:
        return bool(np.all(q >= self.limits[:, 0]) and np.all(q <= self.limits[:, 1]))

    def set_servo_angle(self, servo_id=None, angle=None, speed=None, mvacc=None, mvtime=None, relative=False,
                        is_radian=None, wait=False, timeout=None, radius=None, **kwargs):
        self._rec("set_servo_angle", angle=list(angle), speed=speed, wait=wait)
        if self.error_code:
            return API_HAS_ERROR
        if self.mode != 0 or self.state != 0:
            return API_NOT_READY
        q = np.asarray(angle, dtype=np.float64)
        if not self._in_limits(q):
            return self._stop_with(23)
        self.q = q
        return 0

    def set_servo_angle_j(self, angles, speed=None, mvacc=None, mvtime=None, is_radian=None, **kwargs):
        self._rec("set_servo_angle_j", list(angles))
        if self.error_code:
            return API_HAS_ERROR
        if self.mode != 1 or self.state != 0:
            return API_NOT_READY
        q = np.asarray(angles, dtype=np.float64)
        if not self._in_limits(q):
            return self._stop_with(23)
        self.servo_times.append(self.clock())
        self.servo_targets.append(q.tolist())
        self.q = q
        if self.fault_after_servo and len(self.servo_times) == self.fault_after_servo[0]:
            self._stop_with(self.fault_after_servo[1])
        if self.drift_after_servo and len(self.servo_times) >= self.drift_after_servo[0]:
            self.q = q + self.drift_after_servo[1]
        return 0

    def disconnect(self):
        self._rec("disconnect")
        self.connected = False


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class InspireEmulator:
    """The RH56 on a loopback Modbus TCP server; use as a context manager (`.port`)."""

    def __init__(self, object_at_units: dict[int, int] | None = None, step_units: int = 100, framer: str = "socket") -> None:
        self.angles = np.full(6, 1000, dtype=np.int64)
        self.targets = np.full(6, 1000, dtype=np.int64)
        self.force_set = np.full(6, 500, dtype=np.int64)
        self.speed_set = np.full(6, 1000, dtype=np.int64)
        self.forces = np.zeros(6, dtype=np.int64)
        self.error = np.zeros(6, dtype=np.int64)
        self.status = np.full(6, 2, dtype=np.int64)
        self.object_at_units = dict(object_at_units or {})
        self.step_units = step_units
        self.framer = framer
        self.writes: list[tuple[int, list[int]]] = []
        self.port = free_port()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server = None
        self._thread: threading.Thread | None = None

    # -------------------------------------------------------------- the hand's behaviour
    def inject_error(self, dof: int, bit: int) -> None:
        self.error[dof] |= 1 << bit
        self.status[dof] = 7

    def _step(self) -> None:
        for d in range(6):
            if self.error[d]:
                continue
            a, t = int(self.angles[d]), int(self.targets[d])
            step = max(1, self.step_units * int(self.speed_set[d]) // 1000)
            if t < a:  # closing
                stop = self.object_at_units.get(d)
                nxt = max(t, a - step)
                if stop is not None and nxt <= stop < a or (stop is not None and a == stop and t < stop):
                    self.angles[d] = stop
                    self.forces[d] = self.force_set[d]
                    self.status[d] = 3
                    continue
                self.angles[d] = nxt
                self.forces[d] = 0
                self.status[d] = 2 if nxt == t else 1
            elif t > a:  # opening
                self.angles[d] = min(t, a + step)
                self.forces[d] = 0
                self.status[d] = 2 if self.angles[d] == t else 0
            elif self.status[d] != 3:
                self.status[d] = 2

    async def _action(self, func_code, start_address, address, count, registers, set_values):
        def put(addr: int, values) -> None:
            off = addr - start_address
            registers[off:off + len(values)] = [int(v) & 0xFFFF for v in values]

        if set_values is not None:
            values = [int(v) for v in set_values]
            self.writes.append((address, values))
            signed = np.array([v - 0x10000 if v >= 0x8000 else v for v in values])
            if address == REG_ANGLE_SET:
                self.targets = np.where(signed == -1, self.targets, signed)
                if np.any(self.status == 3):  # a new target releases the contact
                    self.status = np.where((self.status == 3) & (self.targets > self.angles), 0, self.status)
            elif address == REG_FORCE_SET:
                self.force_set = signed
            elif address == REG_SPEED_SET:
                self.speed_set = signed
            elif address == REG_CLEAR_ERROR and values[0] == 1:
                self.error[:] = 0
                self.status[:] = 2
            return None
        if address == REG_ANGLE_ACT:
            self._step()
        put(REG_ANGLE_ACT, self.angles.tolist())
        put(REG_FORCE_ACT, self.forces.tolist())
        put(REG_ERROR, [int(self.error[i]) | (int(self.error[i + 1]) << 8) for i in (0, 2, 4)])
        put(REG_STATUS, [int(self.status[i]) | (int(self.status[i + 1]) << 8) for i in (0, 2, 4)])
        return None

    # -------------------------------------------------------------- the server
    def __enter__(self) -> InspireEmulator:
        from pymodbus import FramerType
        from pymodbus.server import ModbusTcpServer
        from pymodbus.simulator import DataType, SimData, SimDevice

        device = SimDevice(1, simdata=[SimData(1000, count=700, values=0, datatype=DataType.REGISTERS)], action=self._action)
        ready = threading.Event()

        def run() -> None:
            self._loop = asyncio.new_event_loop()
            asyncio.set_event_loop(self._loop)
            framer = FramerType.RTU if self.framer == "rtu" else FramerType.SOCKET

            async def start() -> None:
                self._server = ModbusTcpServer(device, address=("127.0.0.1", self.port), framer=framer)
                await self._server.serve_forever(background=True)
                ready.set()

            self._loop.run_until_complete(start())
            self._loop.run_forever()

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()
        assert ready.wait(10), "the Modbus emulator did not start"
        return self

    def __exit__(self, *exc) -> None:
        if self._loop is not None:
            fut = asyncio.run_coroutine_threadsafe(self._server.shutdown(), self._loop)
            try:
                fut.result(5)
            finally:
                self._loop.call_soon_threadsafe(self._loop.stop)
                self._thread.join(5)
