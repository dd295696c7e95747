"""The xArm driver against a double of the SDK's client class: set-up calls, modes, limits, errors, stop."""

from __future__ import annotations

import numpy as np
import pytest

from zerodex.rig.driver_errors import (
    ArmBoundaryError,
    ArmCollisionError,
    ArmError,
    ArmEStopError,
    ArmJointLimitError,
    SafetyError,
)
from zerodex.rig.drivers.arm_xarm import XArmArm, XArmSettings, error_for_code
from zerodex.robot import HOME_QPOS_ARM

from tests.rig.doubles import FakeXArmAPI


def make_arm(**fake_kwargs) -> tuple[XArmArm, list[FakeXArmAPI]]:
    made: list[FakeXArmAPI] = []

    def factory(ip, is_radian=False):
        made.append(FakeXArmAPI(ip, is_radian, **fake_kwargs))
        return made[-1]

    settings = XArmSettings(collision_sensitivity=4, tcp_boundary_mm=(800, -250, 650, -650, 900, 20), reduced_joint_speed_rad_s=1.0)
    return XArmArm("192.168.1.222", settings, api_factory=factory), made


def test_connect_applies_the_safety_settings_and_leaves_position_mode():
    arm, made = make_arm()
    arm.connect()
    api = made[0]
    names = api.names()
    assert names[:3] == ["motion_enable", "set_collision_sensitivity", "set_self_collision_detection"]
    calls = {c[1]: c for c in api.calls}
    assert calls["set_collision_sensitivity"][2] == (4,)
    assert calls["set_reduced_tcp_boundary"][2] == ([800.0, -250.0, 650.0, -650.0, 900.0, 20.0],)
    assert "set_fence_mode" in names and "set_reduced_mode" in names
    assert names.index("set_reduced_mode") > names.index("set_reduced_tcp_boundary")
    assert (api.mode, api.state) == (0, 0)


def test_connect_refuses_a_controller_with_an_error_or_no_answer():
    arm, _ = make_arm(error_code=31)
    with pytest.raises(ArmCollisionError, match="on connect"):
        arm.connect()
    arm, _ = make_arm(connected=False)
    with pytest.raises(ArmError, match="cannot connect"):
        arm.connect()


def test_servo_targets_need_servo_mode_and_follow():
    arm, made = make_arm()
    arm.connect()
    q = np.array(HOME_QPOS_ARM) + 0.01
    with pytest.raises(ArmError, match="set_servo_angle_j"):  # position mode: the controller refuses
        arm.servo(q)
    arm.begin_servo()
    arm.servo(q)
    assert made[0].mode == 1
    np.testing.assert_allclose(arm.measured_q_rad(), q)
    arm.end_servo()
    assert made[0].mode == 0


def test_targets_outside_the_joint_limits_are_refused_before_sending():
    arm, made = make_arm()
    arm.connect()
    arm.begin_servo()
    q = np.array(HOME_QPOS_ARM)
    q[3] = -0.5  # joint4's range starts at -0.19
    with pytest.raises(SafetyError, match="joint4"):
        arm.servo(q)
    assert made[0].servo_targets == []
    with pytest.raises(SafetyError, match="joint4"):
        arm.move_to(q)
    assert "set_servo_angle" not in made[0].names()


@pytest.mark.parametrize(
    "code,cls,reason",
    [(1, ArmEStopError, "stopped"), (2, ArmEStopError, "stopped"), (3, ArmEStopError, "stopped"),
     (22, ArmCollisionError, "collision"), (23, ArmJointLimitError, "driver_error"),
     (31, ArmCollisionError, "collision"), (35, ArmBoundaryError, "stopped"), (11, ArmError, "driver_error")],
)
def test_controller_error_codes_map_to_typed_errors(code, cls, reason):
    err = error_for_code(code, "xArm test")
    assert type(err) is cls and err.reason == reason and err.code == code
    arm, made = make_arm(fault_after_servo=(2, code))
    arm.connect()
    arm.begin_servo()
    arm.servo(np.array(HOME_QPOS_ARM))
    arm.servo(np.array(HOME_QPOS_ARM))  # the fault arrives with this one, in the report stream
    with pytest.raises(cls):
        arm.check()
    with pytest.raises(cls):  # and the next command fails naming it
        arm.servo(np.array(HOME_QPOS_ARM))


def test_stop_sets_the_stop_state_and_never_raises():
    arm, made = make_arm()
    arm.connect()
    arm.stop()
    assert made[0].state == 4 and made[0].names()[-1] == "set_state"
    made[0].set_state = None  # a broken client: stop still returns
    arm.stop()


def test_position_move_waits_at_the_settings_speed():
    arm, made = make_arm()
    arm.connect()
    q = np.array(HOME_QPOS_ARM) + 0.1
    arm.move_to(q)
    call = [c for c in made[0].calls if c[1] == "set_servo_angle"][0]
    assert call[3]["wait"] is True and call[3]["speed"] == pytest.approx(0.35)
    np.testing.assert_allclose(arm.q_rad(), q)


@pytest.mark.parametrize("kwargs", [{"collision_sensitivity": 6}, {"tcp_boundary_mm": (0, 100, 0, 0, 0, 0)},
                                    {"move_speed_rad_s": 2.0}, {"reduced_joint_speed_rad_s": 4.0}])
def test_settings_refuse_unsafe_values(kwargs):
    with pytest.raises(SafetyError):
        XArmSettings(**kwargs)
