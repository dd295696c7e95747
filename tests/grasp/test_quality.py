import numpy as np
import pytest

from zerodex.grasp.errors import GraspError
from zerodex.grasp.quality import contact_wrenches, epsilon_metric

H = 0.05  # half-size of a cube centred at the origin
FACES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def test_a_contact_on_every_face_of_a_cube_is_in_force_closure_and_more_friction_helps():
    eps = epsilon_metric(H * FACES, FACES, np.zeros(3), H)
    assert eps > 0.05
    assert epsilon_metric(H * FACES, FACES, np.zeros(3), H, mu=0.3) < eps
    assert epsilon_metric(H * FACES, FACES, np.zeros(3), H, mu=0.0) == 0.0  # frictionless points: no torque about the face normals


def test_contacts_on_one_side_or_too_few_are_not_in_force_closure():
    one_side = np.array([[H, -0.02, -0.02], [H, 0.02, -0.02], [H, 0.0, 0.03]])
    assert epsilon_metric(one_side, np.tile(FACES[0], (3, 1)), np.zeros(3), H) == 0.0
    # a pinch between two opposite faces cannot resist a torque about the pinch axis beyond friction cones' reach
    pinch = epsilon_metric(H * FACES[:2], FACES[:2], np.zeros(3), H)
    assert pinch == 0.0
    assert epsilon_metric(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3), H) == 0.0


def test_wrenches_are_unit_forces_on_the_cone_and_shapes_are_checked():
    W = contact_wrenches(H * FACES[:1], FACES[:1], np.zeros(3), H, mu=0.6, edges=6)
    assert W.shape == (6, 6)
    f = W[:, :3]
    assert np.allclose(np.linalg.norm(f, axis=1), 1.0)
    assert np.allclose(f @ -FACES[0], 1.0 / np.sqrt(1 + 0.36))  # on the rim of a mu = 0.6 cone, pushing inwards
    with pytest.raises(GraspError):
        contact_wrenches(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros(3), H)
