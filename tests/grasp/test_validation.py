import numpy as np
import pytest

from tests.grasp.helpers import can_object, closed_can_wrap
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import HandModel
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.validation import AXES, ValidationProtocol, validate_grasp

FAST = ValidationProtocol(duration_s=0.3)


@pytest.fixture(scope="module")
def scene():
    return GraspScene(can_object(), HandModel.load())


@pytest.fixture(scope="module")
def wrap(scene):
    return closed_can_wrap(scene)


def test_a_wrap_around_the_can_holds_under_all_twelve_loads(scene, wrap):
    T, closed = wrap
    r = validate_grasp(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, FAST)
    assert r.passed, r.reason
    assert [a.axis for a in r.axes] == list(AXES)
    assert all(a.translation_m < 0.05 and a.rotation_deg < 15 for a in r.axes)
    assert "thumb" in r.touching and len(r.touching) >= 3
    assert r.force_n == pytest.approx(scene.mass_kg * 9.81)
    assert r.torque_nm == pytest.approx(r.force_n * scene.object.size_m)


def test_a_grasp_beside_the_object_fails_for_lack_of_touch(scene, wrap):
    T, closed = wrap
    beside = T.copy()
    beside[:3, 3] += 0.12 * T[:3, 1]  # slid 12 cm along the palm's lateral axis, off the can
    r = validate_grasp(scene, beside, closed.q_grasp_rad, closed.q_squeeze_rad, FAST)
    assert not r.passed and r.reason.startswith("touch:") and r.axes == ()


def test_a_hand_sunk_into_the_object_fails_for_penetration(scene, wrap):
    T, closed = wrap
    sunk = T.copy()
    sunk[:3, 3] += 0.03 * T[:3, 2]  # 3 cm along the approach axis: the palm 2 cm inside the can
    r = validate_grasp(scene, sunk, closed.q_grasp_rad, closed.q_squeeze_rad, FAST)
    assert not r.passed and r.reason.startswith("penetration:") and r.penetration_m > 0.01


def test_a_load_beyond_the_grip_fails_at_the_first_axis_and_names_it(scene, wrap):
    T, closed = wrap
    r = validate_grasp(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad,
                       ValidationProtocol(duration_s=0.3, force_n=200.0))
    assert not r.passed
    assert r.failed_axis == r.axes[-1].axis and r.reason.startswith(f"axis {r.failed_axis}:")
    assert all(a.passed for a in r.axes[:-1])


def test_protocol_rejects_non_positive_durations():
    with pytest.raises(GraspError, match="duration_s"):
        ValidationProtocol(duration_s=0.0)
    with pytest.raises(GraspError, match="force_n"):
        ValidationProtocol(force_n=-1.0)


def test_slip_trace_records_every_phase_and_agrees_with_the_pass(scene, wrap):
    from zerodex.grasp.validation import slip_trace

    T, closed = wrap
    tr = slip_trace(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, FAST, sample_every_s=0.1)
    assert list(tr.phases) == ["squeeze", *AXES]
    assert tr.times["+fx"][-1] == pytest.approx(0.3) and tr.phases["+fx"].shape == (4, 2)
    for axis in AXES:  # the grasp of the first test holds: every phase ends within the limits
        t, r = tr.final(axis)
        assert t < 0.05 and r < 15.0
    # a load far beyond the grip: the object leaves, and the trace shows it moving on
    tr = slip_trace(scene, T, closed.q_grasp_rad, closed.q_squeeze_rad, ValidationProtocol(duration_s=0.3, force_n=200.0))
    assert max(tr.final(a)[0] for a in AXES[:6]) > 0.05
    assert max(tr.rate(a, since_s=0.1)[0] for a in AXES[:6]) > 0.1
