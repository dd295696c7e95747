import pytest

from zerodex.geometry import Rig, RigError, StereoPair
from tests.geometry.helpers import make_camera


def test_rig_indexes_cameras_by_name_in_order():
    rig = Rig((make_camera("a"), make_camera("b", eye=(1.0, 1.0, 1.0))), (StereoPair("a", "b"),))
    assert rig.names == ("a", "b")
    assert rig["b"].name == "b" and "a" in rig and len(rig) == 2


def test_duplicate_camera_names_are_rejected():
    with pytest.raises(RigError, match="duplicate camera name 'a'"):
        Rig((make_camera("a"), make_camera("a")))


def test_stereo_pair_must_name_rig_cameras():
    with pytest.raises(RigError, match="stereo pair right camera 'zz'"):
        Rig((make_camera("a"), make_camera("b")), (StereoPair("a", "zz"),))


def test_unknown_camera_lookup_lists_the_known_ones():
    with pytest.raises(RigError, match="cameras: a"):
        Rig((make_camera("a"),))["missing"]


def test_subset_keeps_pairs_only_when_both_remain():
    rig = Rig((make_camera("a"), make_camera("b", eye=(1, 1, 1)), make_camera("c", eye=(-1, 1, 1))), (StereoPair("a", "b"),))
    assert rig.subset(["a", "b"]).stereo_pairs == (StereoPair("a", "b"),)
    assert rig.subset(["c", "a"]).names == ("c", "a") and rig.subset(["c", "a"]).stereo_pairs == ()
