"""The validation pool gives the same outcomes as validating one candidate after another."""

import numpy as np
import pytest

from tests.grasp.helpers import can_object, wrap_pose
from zerodex.grasp.closing import close_fingers
from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp
from zerodex.grasp.hand_model import HandModel, command_from_normalized
from zerodex.grasp.parallel import ValidationPool
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.validation import ValidationProtocol, validate_grasp

FAST = ValidationProtocol(duration_s=0.3)


def _candidates(scene):
    out = []
    for angle, offset, slide in ((60.0, 0.01, 0.0), (240.0, 0.01, 0.0), (60.0, 0.01, 0.12), (90.0, 0.0, 0.0)):
        T = wrap_pose(angle, offset)
        T[:3, 3] += slide * T[:3, 1]
        q_pre = command_from_normalized(np.array([0, 0, 0, 0, 0, 0.3]))
        closed = close_fingers(scene, T, q_pre)
        out.append(Grasp("can", T, q_pre, closed.q_grasp_rad, closed.q_squeeze_rad, (), "template", 0.0, label=f"r{angle:.0f}"))
    return out


def test_two_workers_give_the_serial_outcomes_in_order():
    obj = can_object()
    scene = GraspScene(obj, HandModel.load())
    grasps = _candidates(scene)
    serial = [validate_grasp(scene, g.T_obj_palm, g.q_grasp_rad, g.q_squeeze_rad, FAST) for g in grasps]
    assert any(r.passed for r in serial) and not all(r.passed for r in serial)  # a mix to tell apart
    with ValidationPool(workers=2) as pool:
        out, batch = pool.validate_grasps(obj, grasps, 3, FAST)
        again = pool.validate(obj, grasps[3:], FAST)  # the worker's scene is reused
    assert batch.workers == 2 and len(batch.results) == 3 and batch.validated_per_s > 0
    for r, s in zip(list(batch.results) + list(again.results), serial):
        assert (r.passed, r.reason, r.sim_steps) == (s.passed, s.reason, s.sim_steps)
        assert [a.translation_m for a in r.axes] == pytest.approx([a.translation_m for a in s.axes], abs=1e-9)
    assert [g.validation is not None for g in out] == [True, True, True, False]


def test_a_pool_needs_a_worker():
    with pytest.raises(GraspError, match="workers must be at least 1"):
        ValidationPool(workers=0)
