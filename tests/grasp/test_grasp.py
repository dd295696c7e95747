import numpy as np
import pytest

from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp
from zerodex.grasp.hand_model import joint_angles_12


def _grasp(**kw):
    args = dict(object_name="can", T_obj_palm=np.eye(4), q_pregrasp_rad=np.zeros(6), q_grasp_rad=np.full(6, 0.3),
                q_squeeze_rad=np.full(6, 0.4), contacts=(), method="template", score=1.0)
    args.update(kw)
    return Grasp(**args)


def test_grasp_gives_twelve_joint_vectors_and_is_read_only():
    g = _grasp()
    assert np.allclose(g.q_grasp_12, joint_angles_12(np.full(6, 0.3)))
    assert g.q_squeeze_12.shape == (12,) and not g.validated
    with pytest.raises(ValueError):
        g.q_grasp_rad[0] = 1.0


def test_grasp_rejects_a_bad_pose_or_command():
    T = np.eye(4)
    T[0, 0] = 2.0
    with pytest.raises(GraspError, match="T_obj_palm"):
        _grasp(T_obj_palm=T)
    with pytest.raises(GraspError, match="q_grasp_rad"):
        _grasp(q_grasp_rad=np.zeros(5))


def test_the_approach_is_the_palm_z_unless_tilted_and_travels_with_the_grasp():
    from zerodex.grasp.validation import ValidationResult

    g = _grasp()
    assert np.allclose(g.approach_palm, (0.0, 0.0, 1.0)) and g.to_json()["approach_palm"] == [0.0, 0.0, 1.0]
    tilted = g.with_approach(np.array([1.0, 0.0, np.sqrt(3.0)]))  # 30 degrees towards the fingertips, unnormalised
    assert np.allclose(tilted.approach_palm, (0.5, 0.0, np.sqrt(3.0) / 2))
    assert np.allclose(g.approach_palm, (0.0, 0.0, 1.0))  # the original is untouched
    v = ValidationResult(passed=True, reason=None, axes=(), penetration_m=0.0, touching=(),
                         distances_m={}, force_n=1.0, torque_nm=0.1, sim_steps=1, wall_s=0.0)
    assert np.allclose(tilted.with_validation(v).approach_palm, tilted.approach_palm)
    with pytest.raises(ValueError):
        tilted.approach_palm[0] = 0.0


def test_an_approach_that_does_not_move_the_palm_onto_the_object_is_refused():
    for bad in ((0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (np.nan, 0.0, 1.0), (0.0, 1.0)):
        with pytest.raises(GraspError, match="approach_palm"):
            _grasp(approach_palm=np.array(bad))


def test_a_grasp_pickled_before_the_approach_direction_existed_unpickles_with_the_palm_z():
    import pickle

    g = _grasp()
    state = dict(g.__dict__)
    del state["approach_palm"]
    old = Grasp.__new__(Grasp)
    old.__setstate__(state)
    assert np.allclose(old.approach_palm, (0.0, 0.0, 1.0)) and old.with_validation(None).object_name == "can"
    again = pickle.loads(pickle.dumps(g.with_approach(np.array([0.5, 0.0, 0.866]))))
    assert np.allclose(again.approach_palm, (0.5, 0.0, 0.866), atol=1e-3)
