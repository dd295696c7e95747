"""Safety checks: workspace box by forward kinematics, joint speed caps, joint ranges, moves, confirmation."""

from __future__ import annotations

import numpy as np
import pytest

from zerodex.env import RobotTrajectory
from zerodex.rig.driver_errors import SafetyError
from zerodex.rig.safety import (
    ArmKinematics,
    SafetyGuard,
    SafetyLimits,
    WorkspaceBox,
    joint_speeds_rad_s,
    resampled,
    slowed_to_caps,
)
from zerodex.robot import HOME_QPOS_ARM, T_FLANGE_PALM

from tests.rig.conftest import sweep_trajectory


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics()


def test_forward_kinematics_matches_the_xarm7_zero_pose_and_the_palm_mount(kin):
    flange, palm = kin.flange_and_palm_m(np.zeros((1, 7)))
    # The xArm7's zero pose: flange pointing down at x = 207 mm, z = 120.5 mm (link7's face) in the base frame.
    np.testing.assert_allclose(flange[0], [0.206, 0.0, 0.1205], atol=2e-3)
    assert np.linalg.norm(palm[0] - flange[0]) == pytest.approx(np.linalg.norm(T_FLANGE_PALM[:3, 3]), abs=1e-9)
    assert palm[0, 2] < flange[0, 2]  # the hand hangs below the flange


def test_a_sweep_inside_the_box_passes_and_reports_peaks(kin):
    guard = SafetyGuard(SafetyLimits(joint_speed_cap_rad_s=(1.0,) * 7), kinematics=kin)
    check = guard.check_trajectory(sweep_trajectory(dq_rad=0.3))
    assert check.peak_joint_speed_rad_s[0] == pytest.approx(0.3 * np.pi / 2, rel=0.02)
    assert check.samples == 101


def test_leaving_the_workspace_names_the_sample_and_point(kin):
    box = WorkspaceBox(lo_m=(-0.25, -0.05, 0.02), hi_m=(0.8, 0.05, 0.9))  # a thin slab around y = 0
    guard = SafetyGuard(SafetyLimits(workspace=box), kinematics=kin)
    with pytest.raises(SafetyError, match=r"sample \d+: the (flange|palm) .* leaves the workspace box"):
        guard.check_trajectory(sweep_trajectory(dq_rad=0.5))


def test_the_box_floor_catches_a_palm_below_the_table(kin):
    q = np.tile(np.zeros(7), (2, 1))  # zero pose: the palm at z = 5.5 cm
    traj = RobotTrajectory(np.array([0.0, 0.01]), q, np.zeros((2, 7)), np.zeros((2, 6)), (), 100.0)
    SafetyGuard(SafetyLimits(workspace=WorkspaceBox(hi_m=(0.8, 0.65, 0.9), lo_m=(-0.25, -0.65, 0.02))), kinematics=kin).check_trajectory(traj)
    high_floor = WorkspaceBox(lo_m=(-0.25, -0.65, 0.08), hi_m=(0.8, 0.65, 0.9))
    with pytest.raises(SafetyError, match="palm"):
        SafetyGuard(SafetyLimits(workspace=high_floor), kinematics=kin).check_trajectory(traj)


def test_joint_speed_above_its_cap_is_refused_and_slowing_fits_it(kin):
    fast = sweep_trajectory(seconds=0.5, dq_rad=0.6)  # peak about 1.9 rad/s
    guard = SafetyGuard(SafetyLimits(joint_speed_cap_rad_s=(1.0,) * 7), kinematics=kin)
    with pytest.raises(SafetyError, match="joint1 at .* exceeds its cap 1.000 rad/s; slowing the trajectory 1.8"):
        guard.check_trajectory(fast)
    slow, factor = slowed_to_caps(fast, (1.0,) * 7)
    assert 1.8 < factor < 2.0
    assert joint_speeds_rad_s(slow).max() <= 1.0 + 1e-6
    guard.check_trajectory(slow)
    assert slowed_to_caps(slow, (1.0,) * 7)[1] == 1.0


def test_joint_ranges_are_checked(kin):
    traj = sweep_trajectory()
    q = traj.q_arm_rad.copy()
    q[10, 5] = 3.5  # joint6 upper limit 3.14
    bad = RobotTrajectory(traj.t_s, q, traj.qd_arm_rad_s, traj.hand_rad, traj.spans, traj.rate_hz)
    with pytest.raises(SafetyError, match="sample 10: joint6"):
        SafetyGuard(SafetyLimits(joint_speed_cap_rad_s=(np.pi,) * 7), kinematics=kin).check_joint_positions(bad.q_arm_rad, "t")


def test_a_position_move_is_checked_along_its_path(kin):
    guard = SafetyGuard(SafetyLimits(workspace=WorkspaceBox(lo_m=(-0.25, -0.05, 0.02), hi_m=(0.8, 0.05, 0.9))), kinematics=kin)
    a = np.array(HOME_QPOS_ARM)
    b = a.copy()
    b[0] += 0.02
    assert len(guard.check_move(a, b)) >= 3
    c = a.copy()
    c[0] = 1.5  # swings far to the side and back
    with pytest.raises(SafetyError, match="leaves the workspace"):
        guard.check_move(a, c)


def test_confirmation_is_asked_once_and_a_refusal_stops():
    asked = []
    guard = SafetyGuard(confirm=lambda msg: asked.append(msg) or True)
    guard.confirm_first_motion("first?")
    guard.confirm_first_motion("second?")
    assert asked == ["first?"]
    with pytest.raises(SafetyError, match="refused"):
        SafetyGuard(confirm=lambda msg: False).confirm_first_motion("go?")
    with pytest.raises(SafetyError, match="no one to ask"):
        SafetyGuard().confirm_first_motion("go?")
    SafetyGuard(dry_run=True).confirm_first_motion("dry runs ask no one")


def test_limits_refuse_caps_above_the_arm_and_empty_boxes():
    with pytest.raises(SafetyError):
        SafetyLimits(joint_speed_cap_rad_s=(4.0,) * 7)
    with pytest.raises(SafetyError):
        WorkspaceBox(lo_m=(0, 0, 0), hi_m=(1, 1, 0))
    assert WorkspaceBox().tcp_boundary_mm() == (800.0, -250.0, 650.0, -650.0, 900.0, 20.0)


def test_resampling_keeps_the_path_and_the_spans():
    traj = sweep_trajectory(seconds=1.0, rate_hz=30.0)
    out = resampled(traj, 100.0)
    assert out.rate_hz == 100.0 and np.allclose(np.diff(out.t_s), 0.01)
    assert out.t_s[-1] == pytest.approx(traj.t_s[-1])
    np.testing.assert_allclose(out.q_arm_rad[-1], traj.q_arm_rad[-1])
    assert [s.kind for s in out.spans] == ["approach", "carry"] and out.spans[-1].stop == len(out.t_s)
    assert resampled(sweep_trajectory(), 100.0).t_s.shape == (101,)
