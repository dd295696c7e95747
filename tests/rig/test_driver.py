"""The driver layer on the xArm SDK double and the Modbus hand emulator: rate, checks first, stop paths, dry run."""

from __future__ import annotations

import numpy as np
import pytest

from zerodex.env import RobotTrajectory, TrajectorySpan
from zerodex.rig.driver_errors import ArmCollisionError, HandFaultError, SafetyError, TrackingError
from zerodex.rig.drivers.arm_xarm import XArmArm
from zerodex.rig.drivers.driver import RobotDriver
from zerodex.rig.drivers.hand_inspire import REG_ANGLE_SET, InspireHand
from zerodex.rig.safety import SafetyGuard, SafetyLimits
from zerodex.robot import HOME_QPOS_ARM, driver_ranges_rad

from tests.rig.conftest import sweep_trajectory
from tests.rig.doubles import FakeXArmAPI, InspireEmulator


class Rig:
    def __init__(self, clock, emulator, confirm=lambda m: True, sleep_hook=None, **fake):
        self.fakes: list[FakeXArmAPI] = []

        def factory(ip, is_radian=False):
            self.fakes.append(FakeXArmAPI(ip, is_radian, clock=clock.now, **fake))
            return self.fakes[-1]

        self.ticks = 0

        def sleep(dt):
            self.ticks += 1
            if sleep_hook:
                sleep_hook(self.ticks)
            clock.sleep(dt)

        self.asked: list[str] = []
        self.guard = SafetyGuard(SafetyLimits(), confirm=lambda m: self.asked.append(m) or confirm(m))
        self.driver = RobotDriver(XArmArm("10.0.0.2", api_factory=factory), InspireHand.modbus_tcp("127.0.0.1", emulator.port),
                                  self.guard, clock=clock.now, sleep=sleep)
        self.driver.connect()
        self.emulator = emulator

    @property
    def api(self) -> FakeXArmAPI:
        return self.fakes[0]

    def angle_writes(self) -> list[list[int]]:
        return [v for a, v in self.emulator.writes if a == REG_ANGLE_SET]


def test_streams_every_sample_at_100_hz_with_hand_targets(clock, emulator):
    rig = Rig(clock, emulator)
    result = rig.driver.move_joints(sweep_trajectory())
    assert result.completed and result.samples_sent == 101 and not result.moved_to_start
    assert len(rig.api.servo_times) == 101
    np.testing.assert_allclose(np.diff(rig.api.servo_times), 0.01, atol=1e-9)
    np.testing.assert_allclose(rig.api.servo_targets[-1], sweep_trajectory().q_arm_rad[-1])
    assert rig.api.mode == 0  # back to position mode at the end
    writes = rig.angle_writes()
    assert 10 <= len(writes) <= 25 and writes[-1] == [500] * 6  # hand closed half way
    assert result.max_tracking_error_rad < 0.02 and len(rig.asked) == 1


def test_a_30_hz_plan_is_resampled_and_rates_above_250_hz_are_refused(clock, emulator):
    rig = Rig(clock, emulator)
    rig.driver.move_joints(sweep_trajectory(rate_hz=30.0))
    np.testing.assert_allclose(np.diff(rig.api.servo_times), 0.01, atol=1e-9)
    with pytest.raises(SafetyError, match="250"):
        RobotDriver(rig.driver.arm, rig.driver.hand, rig.guard, rate_hz=300.0)


def test_a_refused_safety_check_sends_nothing(clock, emulator):
    rig = Rig(clock, emulator)
    writes_before = len(rig.angle_writes())
    with pytest.raises(SafetyError, match="exceeds its cap"):
        rig.driver.move_joints(sweep_trajectory(seconds=0.3, dq_rad=0.6))
    assert rig.api.servo_targets == [] and "set_servo_angle" not in rig.api.names()
    assert len(rig.angle_writes()) == writes_before and rig.asked == []


def test_a_refused_confirmation_sends_nothing(clock, emulator):
    rig = Rig(clock, emulator, confirm=lambda m: False)
    with pytest.raises(SafetyError, match="refused"):
        rig.driver.move_joints(sweep_trajectory())
    assert rig.api.servo_targets == [] and rig.angle_writes() == []


def test_a_far_start_is_reached_by_a_position_move_first(clock, emulator):
    q0 = np.array(HOME_QPOS_ARM)
    q0[0] -= 0.2
    rig = Rig(clock, emulator, q0=q0)
    result = rig.driver.move_joints(sweep_trajectory())
    names = rig.api.names()
    assert result.moved_to_start and names.index("set_servo_angle") < names.index("set_servo_angle_j")
    assert "position move of 0.200 rad" in rig.asked[0]


def test_a_collision_stops_the_arm_and_holds_the_hand(clock, emulator):
    rig = Rig(clock, emulator, fault_after_servo=(40, 31))
    with pytest.raises(ArmCollisionError) as info:
        rig.driver.move_joints(sweep_trajectory())
    assert info.value.reason == "collision"
    assert len(rig.api.servo_targets) == 40
    assert rig.api.calls[-1][1:3] == ("set_state", (4,))
    held = rig.angle_writes()[-1]
    assert all(h <= a for h, a in zip(held, emulator.angles))  # never more open than the fingers were


def test_ctrl_c_stops_the_arm_holds_the_hand_and_propagates(clock, emulator):
    def hook(tick):
        if tick == 30:
            raise KeyboardInterrupt

    rig = Rig(clock, emulator, sleep_hook=hook)
    with pytest.raises(KeyboardInterrupt):
        rig.driver.move_joints(sweep_trajectory())
    assert rig.api.state == 4 and len(rig.api.servo_targets) < 101
    assert rig.angle_writes()[-1] == emulator.targets.tolist()


def test_a_hand_fault_while_streaming_stops_everything(clock, emulator):
    rig = Rig(clock, emulator, sleep_hook=lambda tick: tick == 25 and emulator.inject_error(1, 2))
    with pytest.raises(HandFaultError, match="ring: over_current"):
        rig.driver.move_joints(sweep_trajectory())
    assert rig.api.state == 4 and 25 <= len(rig.api.servo_targets) <= 36


def test_tracking_error_stops_the_arm(clock, emulator):
    rig = Rig(clock, emulator, drift_after_servo=(20, 0.2))
    with pytest.raises(TrackingError, match="tracking error 0.2"):
        rig.driver.move_joints(sweep_trajectory())
    assert rig.api.state == 4


def _carry_closed(holding: str) -> RobotTrajectory:
    traj = sweep_trajectory(seconds=3.0, close_hand=False)  # the hand needs about 2 s to close
    r = driver_ranges_rad()
    hand = np.tile(r[:, 0], (len(traj.t_s), 1))
    hand[:, :4] = r[:4, 1]  # the four fingers commanded fully closed from the start
    spans = (TrajectorySpan("close", 0, 20), TrajectorySpan("carry", 20, len(traj.t_s), holding))
    return RobotTrajectory(traj.t_s, traj.q_arm_rad, traj.qd_arm_rad_s, hand, spans, traj.rate_hz)


def test_a_hand_that_closes_on_nothing_while_carrying_reports_grasp_lost(clock, emulator):
    rig = Rig(clock, emulator)
    result = rig.driver.move_joints(_carry_closed("cup"))
    assert not result.completed and result.stop_reason == "grasp_lost" and result.stopped_span == "carry"
    assert result.hand_fully_closed and rig.api.state == 4


def test_a_hand_stalled_on_the_object_completes_the_carry(clock):
    with InspireEmulator(object_at_units={0: 400, 1: 400, 2: 400, 3: 400}) as emu:
        rig = Rig(clock, emu)
        result = rig.driver.move_joints(_carry_closed("cup"))
    assert result.completed and result.hand_stalled and not result.hand_fully_closed


def test_state_reports_arm_and_hand(clock, emulator):
    rig = Rig(clock, emulator)
    state = rig.driver.state()
    np.testing.assert_allclose(state.q_arm_rad, HOME_QPOS_ARM)
    np.testing.assert_allclose(state.hand_rad, driver_ranges_rad()[:, 0])
    rig.driver.hand_command(driver_ranges_rad().mean(axis=1))
    assert rig.angle_writes()[-1] == [500] * 6


def test_dry_run_records_and_echoes_what_would_be_sent_without_waiting():
    import time

    lines: list[str] = []
    driver = RobotDriver.dry_run(np.array(HOME_QPOS_ARM), echo=lines.append)
    t0 = time.perf_counter()
    result = driver.move_joints(sweep_trajectory(seconds=5.0))
    assert time.perf_counter() - t0 < 2.0  # 5 s of motion, simulated clock
    assert result.completed and result.samples_sent == 501
    assert driver.log.count("arm", "servo") == 501 and driver.log.count("hand", "angle_set") >= 10
    assert any("arm.set_mode mode=1" in line for line in lines)
    assert sum("arm.servo" in line for line in lines) == 6  # one line a second
    with pytest.raises(SafetyError):  # the checks run in a dry run too
        driver.move_joints(sweep_trajectory(seconds=0.3, dq_rad=0.6))
