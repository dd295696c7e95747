"""The Inspire RH56 hand over Modbus (TCP, default port 6000, or RTU over a serial line) with pymodbus.

Registers (the maker's manual; holding registers, device id 1 by default):

    CLEAR_ERROR 1004   write 1 to clear the fault bits
    ANGLE_SET   1486   6 x int16 targets, 0 (closed) .. 1000 (open); -1 keeps a DoF's target
    FORCE_SET   1498   6 x force limits, 0 .. 1000 (grams)
    SPEED_SET   1522   6 x speeds, 0 .. 1000
    ANGLE_ACT   1546   6 x measured angles, same units as ANGLE_SET
    FORCE_ACT   1582   6 x measured forces (grams, signed)
    ERROR       1606   3 registers, one byte per DoF (low byte first): bit0 stall, bit1
                       over-temperature, bit2 over-current, bit3 motor fault, bit4 communication
    STATUS      1612   3 registers, one byte per DoF: 0 releasing, 1 grasping, 2 position
                       reached, 3 force reached, 5 current stop, 6 stall stop, 7 fault

DoF order little, ring, middle, index, thumb bend, thumb rotation: `zerodex.robot.HAND_DOF_NAMES`.

The one table from our commands to the hand's units (`rad_to_units`): each DoF's driving joint
angle q (rad) in its range [lo, hi] of `zerodex.robot.driver_ranges_rad()` maps linearly as

    units = round(1000 * (hi - q) / (hi - lo))     (q = lo: 1000, open; q = hi: 0, closed)

i.e. 1000 x (1 - normalized command) of `zerodex.robot.hand_command`; `unit_table()` lists it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from zerodex.rig.driver_errors import HandError, HandFaultError
from zerodex.robot import HAND_DOF_NAMES, check_command_rad, driver_ranges_rad, rad_to_normalized

REG_CLEAR_ERROR = 1004
REG_ANGLE_SET = 1486
REG_FORCE_SET = 1498
REG_SPEED_SET = 1522
REG_ANGLE_ACT = 1546
REG_FORCE_ACT = 1582
REG_ERROR = 1606
REG_STATUS = 1612
MODBUS_TCP_PORT = 6000
UNITS_OPEN = 1000
UNITS_CLOSED = 0
UNITS_KEEP = -1

ERROR_BITS: dict[int, str] = {0: "stall", 1: "over_temperature", 2: "over_current", 3: "motor_fault", 4: "communication"}
STATUS_NAMES: dict[int, str] = {0: "releasing", 1: "grasping", 2: "position_reached", 3: "force_reached",
                                5: "current_stop", 6: "stall_stop", 7: "fault"}
#: Statuses that mean a DoF stopped on something before its target (it closed on an object).
STALL_STATUSES = frozenset({3, 5, 6})
#: A finger within this many units of 0 is at its closed limit.
CLOSED_LIMIT_UNITS = 30


def rad_to_units(q_hand_rad: np.ndarray) -> np.ndarray:
    """(6,) int: RH56 angle units of a (6,) driver command in radians (checked against the ranges)."""
    q = check_command_rad(q_hand_rad)
    units = np.rint(UNITS_OPEN * (1.0 - rad_to_normalized(q)))
    return np.clip(units, UNITS_CLOSED, UNITS_OPEN).astype(np.int64)


def units_to_rad(units: np.ndarray) -> np.ndarray:
    """(6,) float64: driver angles (rad) of RH56 angle units (readings may overshoot a little)."""
    u = np.asarray(units, dtype=np.float64).reshape(6)
    r = driver_ranges_rad()
    return r[:, 0] + (1.0 - u / UNITS_OPEN) * (r[:, 1] - r[:, 0])


def unit_table() -> list[dict[str, float | str]]:
    """The mapping as rows: DoF, its angle at 1000 (open) and at 0 (closed), radians per unit."""
    r = driver_ranges_rad()
    return [{"dof": dof, "rad_at_1000": float(lo), "rad_at_0": float(hi), "rad_per_unit": float((hi - lo) / UNITS_OPEN)}
            for dof, (lo, hi) in zip(HAND_DOF_NAMES, r)]


@dataclass(frozen=True)
class HandReading:
    """One poll of the hand: angles (6,) units, forces (6,) grams, status and error bytes (6,) each."""

    angles_units: np.ndarray
    forces_g: np.ndarray
    status: np.ndarray
    error: np.ndarray

    @property
    def stalled(self) -> bool:
        """Some DoF stopped on something (force reached, current or stall stop)."""
        return bool(np.any(np.isin(self.status, list(STALL_STATUSES))))

    @property
    def fully_closed(self) -> bool:
        """The four fingers are at their closed limit (the hand closed on nothing)."""
        return bool(np.all(self.angles_units[:4] <= CLOSED_LIMIT_UNITS))


class InspireHand:
    """The RH56 on a pymodbus client (`modbus_tcp` or `modbus_rtu` make one)."""

    def __init__(self, client: Any, device_id: int = 1, where: str = "Inspire hand") -> None:
        self.client = client
        self.device_id = int(device_id)
        self.where = where
        self.last_target_units: np.ndarray | None = None

    @classmethod
    def modbus_tcp(cls, host: str, port: int = MODBUS_TCP_PORT, device_id: int = 1, timeout_s: float = 1.0,
                   rtu_framing: bool = False) -> InspireHand:
        """Modbus TCP (the RH56's Ethernet version), or with `rtu_framing` RTU frames over a TCP
        socket (a serial-to-Ethernet converter in transparent mode)."""
        from pymodbus import FramerType
        from pymodbus.client import ModbusTcpClient

        framer = FramerType.RTU if rtu_framing else FramerType.SOCKET
        return cls(ModbusTcpClient(host, port=int(port), framer=framer, timeout=timeout_s, retries=1), device_id,
                   f"Inspire hand {host}:{port}" + (" (RTU over TCP)" if rtu_framing else ""))

    @classmethod
    def modbus_rtu(cls, port: str, baudrate: int = 115200, device_id: int = 1, timeout_s: float = 1.0,
                   parity: str = "N", stopbits: int = 1) -> InspireHand:
        """Modbus RTU on a serial line through pyserial: `port` is a device (/dev/ttyUSB0 through an
        RS485 adapter, COM3) or a pyserial URL (socket://HOST:PORT, rfc2217://HOST:PORT for a
        serial server). The RH56 ships at 115200 baud, 8 data bits, no parity, 1 stop bit."""
        from pymodbus import FramerType
        from pymodbus.client import ModbusSerialClient

        if parity not in ("N", "E", "O") or stopbits not in (1, 2):
            raise HandError(f"Inspire hand {port}: parity must be N, E or O and stopbits 1 or 2, got {parity!r}, {stopbits!r}")
        try:
            client = ModbusSerialClient(str(port), framer=FramerType.RTU, baudrate=int(baudrate), bytesize=8, parity=parity,
                                        stopbits=int(stopbits), timeout=timeout_s, retries=1)
        except RuntimeError as exc:  # pymodbus says so when pyserial is missing
            raise HandError(f"Inspire hand {port}: Modbus RTU needs the pyserial package: {exc}") from None
        return cls(client, device_id, f"Inspire hand {port}@{baudrate}")

    # ------------------------------------------------------------------ set-up
    def connect(self, speed_units: int = 500, force_limit_units: int = 500) -> None:
        """Connect, refuse a hand that reports a fault, set the speeds and force limits."""
        try:
            ok = self.client.connect()
        except Exception as exc:  # pymodbus raises ConnectionException and OSErrors
            raise HandError(f"{self.where}: cannot connect: {exc}") from None
        if not ok:
            what = "cannot open the serial port" if type(self.client).__name__ == "ModbusSerialClient" else "no Modbus server answered"
            raise HandError(f"{self.where}: cannot connect ({what})")
        self.check()
        self.write(REG_SPEED_SET, _six_units(speed_units, "speed"))
        self.write(REG_FORCE_SET, _six_units(force_limit_units, "force limit"))

    def close(self) -> None:
        try:
            self.client.close()
        except Exception:
            pass

    def clear_errors(self) -> None:
        self.write(REG_CLEAR_ERROR, [1])

    # ------------------------------------------------------------------ commands
    def command_rad(self, q_hand_rad: np.ndarray) -> np.ndarray:
        """Send a (6,) driver command in radians; returns the units written."""
        units = rad_to_units(q_hand_rad)
        self.command_units(units)
        return units

    def command_units(self, units: np.ndarray) -> None:
        u = np.asarray(units, dtype=np.int64).reshape(-1)
        if u.shape != (6,) or np.any((u < UNITS_CLOSED) & (u != UNITS_KEEP)) or np.any(u > UNITS_OPEN):
            raise HandError(f"{self.where}: ANGLE_SET needs 6 values in 0..1000 (or -1), got {u.tolist()}")
        self.write(REG_ANGLE_SET, u.tolist())
        keep = u == UNITS_KEEP
        if self.last_target_units is not None:
            u = np.where(keep, self.last_target_units, u)
        self.last_target_units = u

    def hold(self) -> np.ndarray:
        """Hold the hand where it is, never opening it (it may hold something): a DoF that was
        closing keeps its target, one that was opening stops at its measured angle. Returns the
        targets written."""
        act = self.angles_units()
        target = act if self.last_target_units is None else np.minimum(self.last_target_units, act)
        self.command_units(target)
        return target

    # ------------------------------------------------------------------ readings
    def angles_units(self) -> np.ndarray:
        return np.asarray(self.read(REG_ANGLE_ACT, 6), dtype=np.int64)

    def angles_rad(self) -> np.ndarray:
        return units_to_rad(self.angles_units())

    def forces_g(self) -> np.ndarray:
        raw = np.asarray(self.read(REG_FORCE_ACT, 6), dtype=np.int64)
        return np.where(raw >= 0x8000, raw - 0x10000, raw).astype(np.float64)

    def error_bytes(self) -> np.ndarray:
        return _bytes_of(self.read(REG_ERROR, 3))

    def status_bytes(self) -> np.ndarray:
        return _bytes_of(self.read(REG_STATUS, 3))

    def reading(self) -> HandReading:
        return HandReading(self.angles_units(), self.forces_g(), self.status_bytes(), self.error_bytes())

    def check(self, reading: HandReading | None = None) -> None:
        """Raise HandFaultError naming each DoF with a fault bit set."""
        err = reading.error if reading is not None else self.error_bytes()
        faults = {dof: tuple(name for bit, name in ERROR_BITS.items() if int(e) & (1 << bit))
                  for dof, e in zip(HAND_DOF_NAMES, err) if int(e)}
        if faults:
            text = "; ".join(f"{dof}: {', '.join(names) or 'unknown bits'}" for dof, names in faults.items())
            raise HandFaultError(f"{self.where}: fault reported: {text} (clear it with CLEAR_ERROR {REG_CLEAR_ERROR})", faults)

    # ------------------------------------------------------------------ Modbus
    def read(self, address: int, count: int) -> list[int]:
        try:
            rr = self.client.read_holding_registers(address, count=count, device_id=self.device_id)
        except Exception as exc:
            raise HandError(f"{self.where}: reading {count} register(s) at {address} failed: {exc}") from None
        if rr.isError():
            raise HandError(f"{self.where}: reading {count} register(s) at {address}: {rr}")
        return list(rr.registers)

    def write(self, address: int, values: list[int]) -> None:
        regs = [int(v) & 0xFFFF for v in values]
        try:
            rr = self.client.write_registers(address, regs, device_id=self.device_id)
        except Exception as exc:
            raise HandError(f"{self.where}: writing {len(regs)} register(s) at {address} failed: {exc}") from None
        if rr.isError():
            raise HandError(f"{self.where}: writing {len(regs)} register(s) at {address}: {rr}")


def _bytes_of(registers: list[int]) -> np.ndarray:
    """6 per-DoF bytes from 3 registers, low byte first."""
    out = []
    for r in registers:
        out += [r & 0xFF, (r >> 8) & 0xFF]
    return np.asarray(out[:6], dtype=np.int64)


def _six_units(value: int | list[int], what: str) -> list[int]:
    v = np.broadcast_to(np.asarray(value, dtype=np.int64), (6,))
    if np.any(v < 0) or np.any(v > 1000):
        raise HandError(f"Inspire hand: {what} must lie in 0..1000, got {v.tolist()}")
    return v.tolist()
