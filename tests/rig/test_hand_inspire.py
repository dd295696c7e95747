"""The Inspire RH56 driver against the loopback Modbus emulator: units, registers, faults, stall, hold."""

from __future__ import annotations

import numpy as np
import pytest

from zerodex.rig.driver_errors import HandError, HandFaultError
from zerodex.rig.drivers.hand_inspire import (
    REG_ANGLE_SET,
    REG_FORCE_SET,
    REG_SPEED_SET,
    InspireHand,
    rad_to_units,
    unit_table,
    units_to_rad,
)
from zerodex.robot import driver_ranges_rad

from tests.rig.doubles import InspireEmulator, free_port


def test_units_table_open_is_1000_closed_is_0_and_round_trips():
    r = driver_ranges_rad()
    np.testing.assert_array_equal(rad_to_units(r[:, 0]), [1000] * 6)
    np.testing.assert_array_equal(rad_to_units(r[:, 1]), [0] * 6)
    mid = rad_to_units(r.mean(axis=1))
    np.testing.assert_array_equal(mid, [500] * 6)
    q = r[:, 0] + np.array([0.1, 0.3, 0.5, 0.7, 0.9, 0.25]) * (r[:, 1] - r[:, 0])
    np.testing.assert_allclose(units_to_rad(rad_to_units(q)), q, atol=np.max(r[:, 1] - r[:, 0]) / 1000)
    rows = unit_table()
    assert [row["dof"] for row in rows] == ["little", "ring", "middle", "index", "thumb_bend", "thumb_rotation"]
    assert rows[0]["rad_at_0"] == pytest.approx(1.47)


def test_out_of_range_command_is_refused():
    with pytest.raises(Exception, match="outside"):
        rad_to_units(np.array([2.0, 0, 0, 0, 0, 0]))


def test_connect_sets_speed_and_force_then_commands_reach_the_registers(emulator):
    hand = InspireHand.modbus_tcp("127.0.0.1", emulator.port)
    hand.connect(speed_units=800, force_limit_units=300)
    assert (REG_SPEED_SET, [800] * 6) in emulator.writes and (REG_FORCE_SET, [300] * 6) in emulator.writes
    r = driver_ranges_rad()
    sent = hand.command_rad(r[:, 0] + 0.5 * (r[:, 1] - r[:, 0]))
    assert emulator.writes[-1] == (REG_ANGLE_SET, sent.tolist())
    for _ in range(10):
        reading = hand.reading()
    np.testing.assert_array_equal(reading.angles_units, [500] * 6)
    assert list(reading.status) == [2] * 6 and not reading.stalled
    hand.close()


def test_a_finger_meeting_an_object_stalls_with_force_and_status():
    with InspireEmulator(object_at_units={3: 400, 0: 300}) as emu:
        hand = InspireHand.modbus_tcp("127.0.0.1", emu.port)
        hand.connect(force_limit_units=450)
        hand.command_units(np.array([0, 0, 0, 0, 1000, 1000]))
        for _ in range(30):
            reading = hand.reading()
        assert reading.angles_units[3] == 400 and reading.angles_units[0] == 300
        assert reading.forces_g[3] == 450 and reading.status[3] == 3
        assert reading.stalled and not reading.fully_closed
        assert reading.angles_units[1] == 0  # the ring finger met nothing


def test_fully_closed_on_nothing_is_seen():
    with InspireEmulator() as emu:
        hand = InspireHand.modbus_tcp("127.0.0.1", emu.port)
        hand.connect()
        hand.command_units(np.array([0, 0, 0, 0, 1000, 1000]))
        for _ in range(30):
            reading = hand.reading()
        assert reading.fully_closed and not reading.stalled


def test_error_bits_raise_naming_the_dof_and_clear(emulator):
    hand = InspireHand.modbus_tcp("127.0.0.1", emulator.port)
    hand.connect()
    emulator.inject_error(2, 0)
    emulator.inject_error(5, 1)
    with pytest.raises(HandFaultError) as info:
        hand.check()
    assert info.value.faults == {"middle": ("stall",), "thumb_rotation": ("over_temperature",)}
    assert info.value.reason == "driver_error"
    hand.clear_errors()
    hand.check()


def test_connect_refuses_a_faulted_hand():
    with InspireEmulator() as emu:
        emu.inject_error(0, 2)
        with pytest.raises(HandFaultError, match="little: over_current"):
            InspireHand.modbus_tcp("127.0.0.1", emu.port).connect()


def test_hold_never_opens_the_hand(emulator):
    hand = InspireHand.modbus_tcp("127.0.0.1", emulator.port)
    hand.connect()
    hand.command_units(np.array([200, 200, 200, 200, 1000, 1000]))
    for _ in range(4):
        hand.reading()  # closing: about 800 now
    hand.command_units(np.array([1000, 1000, 0, 0, 1000, 1000]))  # little and ring open again, middle and index close
    held = hand.hold()
    at = emulator.angles.copy()  # where the fingers were when hold() read them
    assert held[2] == 0 and held[3] == 0  # closing DoFs keep closing to their target
    assert held[0] == at[0] and held[1] == at[1] and at[0] < 1000  # opening ones stop where they are
    assert np.all(held <= at)
    assert emulator.writes[-1] == (REG_ANGLE_SET, held.tolist())


def test_an_absent_hand_is_a_hand_error():
    hand = InspireHand.modbus_tcp("127.0.0.1", free_port(), timeout_s=0.2)
    with pytest.raises(HandError, match="cannot connect"):
        hand.connect()


def test_rtu_frames_over_tcp_reach_the_same_registers():
    with InspireEmulator(framer="rtu") as emu:
        hand = InspireHand.modbus_tcp("127.0.0.1", emu.port, rtu_framing=True)
        hand.connect()
        hand.command_units(np.array([900] * 6))
        assert emu.writes[-1] == (REG_ANGLE_SET, [900] * 6)


def test_modbus_rtu_through_pyserial_reaches_the_registers():
    """The serial client (pyserial's socket:// URL, as for an RS485-to-Ethernet serial server) to the
    emulator speaking RTU frames: the serial client's framing, CRC and timing code paths."""
    with InspireEmulator(framer="rtu", object_at_units={2: 600}) as emu:
        hand = InspireHand.modbus_rtu(f"socket://127.0.0.1:{emu.port}", 115200)
        hand.connect(speed_units=1000)
        hand.command_units(np.array([0] * 6))
        assert emu.writes[-1] == (REG_ANGLE_SET, [0] * 6)
        for _ in range(12):
            reading = hand.reading()
        assert reading.angles_units[2] == 600 and reading.status[2] == 3 and reading.stalled
        emu.inject_error(4, 1)
        with pytest.raises(HandFaultError, match="thumb_bend: over_temperature"):
            hand.check()
        hand.close()


def test_modbus_rtu_on_a_pseudo_terminal():
    """A real tty: the driver opens the slave side of a pty pair; a relay thread carries the bytes
    between its master side and the emulator (RTU frames), as a USB-RS485 adapter carries them to the hand."""
    import os
    import pty
    import select
    import socket
    import threading
    import tty

    with InspireEmulator(framer="rtu") as emu:
        master, slave = pty.openpty()
        tty.setraw(slave)
        link = socket.create_connection(("127.0.0.1", emu.port))
        done = threading.Event()

        def relay() -> None:
            while not done.is_set():
                ready, _, _ = select.select([master, link], [], [], 0.05)
                if master in ready:
                    link.sendall(os.read(master, 4096))
                if link in ready:
                    data = link.recv(4096)
                    if not data:
                        return
                    os.write(master, data)

        thread = threading.Thread(target=relay, daemon=True)
        thread.start()
        try:
            hand = InspireHand.modbus_rtu(os.ttyname(slave), 115200)
            assert "/dev/pts/" in hand.where
            hand.connect(speed_units=1000)
            hand.command_units(np.array([500] * 6))
            for _ in range(8):
                reading = hand.reading()
            np.testing.assert_array_equal(reading.angles_units, [500] * 6)
            assert (REG_SPEED_SET, [1000] * 6) in emu.writes
            hand.close()
        finally:
            done.set()
            thread.join(2)
            link.close()
            os.close(master)
            os.close(slave)


def test_a_missing_serial_port_is_a_hand_error(tmp_path):
    hand = InspireHand.modbus_rtu(str(tmp_path / "ttyUSB9"), 115200)
    with pytest.raises(HandError, match="cannot open the serial port"):
        hand.connect()
    with pytest.raises(HandError, match="parity"):
        InspireHand.modbus_rtu("/dev/ttyUSB0", parity="X")
