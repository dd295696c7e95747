"""RealEnv on the doubles: the Env protocol, capture and poses, execution reports for each ending."""

from __future__ import annotations

import numpy as np
import pytest

from zerodex.env import Env
from zerodex.rig.drivers.arm_xarm import XArmArm
from zerodex.rig.drivers.driver import RobotDriver
from zerodex.rig.drivers.hand_inspire import InspireHand
from zerodex.rig.pose_estimation import ArucoPoseEstimator
from zerodex.rig.real_env import RealEnv
from zerodex.rig.safety import SafetyGuard
from zerodex.rig.sources import Frame

from tests.rig.conftest import sweep_trajectory
from tests.rig.doubles import FakeXArmAPI
from tests.rig.test_driver import _carry_closed
from tests.rig.test_pose_estimation import pose_error, scene


class ImageSource:
    def __init__(self, name, rgb):
        self.name, self.rgb = name, rgb

    def open(self):
        pass

    def read(self):
        return Frame(self.rgb, None, 0.0)

    def close(self):
        pass


def make_env(clock, emulator, **fake):
    capture, catalog, truth = scene()
    fakes = []

    def factory(ip, is_radian=False):
        fakes.append(FakeXArmAPI(ip, is_radian, clock=clock.now, **fake))
        return fakes[-1]

    driver = RobotDriver(XArmArm("10.0.0.2", api_factory=factory), InspireHand.modbus_tcp("127.0.0.1", emulator.port),
                         SafetyGuard(confirm=lambda m: True), clock=clock.now, sleep=clock.sleep)
    driver.connect()
    sources = {n: ImageSource(n, capture.images[n]) for n in capture.camera_names}
    T_world_base = np.eye(4)
    T_world_base[:3, 3] = [-0.3, 0.0, 0.0]
    env = RealEnv(capture.rig, sources, driver, ArucoPoseEstimator(), catalog, instruction="pick up the can",
                  T_world_base=T_world_base)
    return env, truth, fakes


def test_real_env_is_an_env_and_estimates_poses_from_its_capture(clock, emulator):
    env, truth, _ = make_env(clock, emulator)
    assert isinstance(env, Env)
    objects = {o.name: o for o in env.known_objects()}  # takes a capture first
    assert env.last_capture is not None and env.last_capture.capture.instruction == "pick up the can"
    assert pose_error(objects["can"].T_world_obj, truth)[0] < 0.002
    assert env.robot_state().q_arm_rad.shape == (7,)
    assert env.T_world_base()[0, 3] == -0.3
    from zerodex.env import EnvError
    with pytest.raises(EnvError, match="not registered"):
        RealEnv(env.rig, env.sources, env.driver).T_world_base()


def test_a_completed_execution_reports_its_tracking(clock, emulator):
    env, _, _ = make_env(clock, emulator)
    report = env.execute(sweep_trajectory())
    assert report.completed and report.reason is None and report.duration_s == pytest.approx(1.0)
    assert report.max_tracking_error_rad < 0.02


@pytest.mark.parametrize("code,reason", [(31, "collision"), (22, "collision"), (1, "stopped"), (35, "stopped"), (23, "driver_error")])
def test_controller_errors_become_report_reasons_with_the_span(clock, emulator, code, reason):
    env, _, fakes = make_env(clock, emulator, fault_after_servo=(70, code))
    report = env.execute(sweep_trajectory())
    assert not report.completed and report.reason == reason
    assert report.failed_span == "carry" and report.failed_at_s == pytest.approx(0.69)
    assert fakes[0].state == 4


def test_safety_refusal_and_grasp_loss_become_reports(clock, emulator):
    env, _, fakes = make_env(clock, emulator)
    report = env.execute(sweep_trajectory(seconds=0.3, dq_rad=0.6))
    assert report.reason == "stopped" and "exceeds its cap" in report.detail and fakes[0].servo_targets == []
    report = env.execute(_carry_closed("can"))
    assert report.reason == "grasp_lost" and report.failed_span == "carry" and report.hand_fully_closed
