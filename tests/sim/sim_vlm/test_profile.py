"""Noise profiles: the fixed default, the named set, TOML parsing and its error messages."""

from pathlib import Path

import pytest

from zerodex.sim.sim_vlm.errors import ProfileError
from zerodex.sim.sim_vlm.profile import (
    NoiseProfile,
    load_profile,
    parse_profile,
    profile_names,
)


def test_default_profile_has_the_fixed_values_of_the_issue():
    p = load_profile("default")
    assert p.name == "default"
    assert p.point.sigma_px_at_640x480 == 8.0
    assert p.occlusion.visible_fraction_threshold == 0.3
    assert p.occlusion.occluder_probability == 0.6
    assert p.distractor.probability == 0.05
    assert p.box.edge_sigma_fraction == 0.10
    assert p.ray_vote.top_m == 3
    assert (p.plan.wrong_mode_probability, p.plan.swap_roles_probability, p.plan.wrong_best_view_probability) == (0, 0, 0)
    assert p.latency.enabled is False


def test_default_toml_spells_every_field_so_code_defaults_cannot_drift_it():
    text = (Path(__import__("zerodex.sim.sim_vlm.profiles", fromlist=["x"]).__file__).parent / "default.toml").read_text()
    assert parse_profile(text) == NoiseProfile(name="default", description=parse_profile(text).description)
    for section in ("point", "occlusion", "distractor", "box", "ray_vote", "plan", "latency"):
        assert f"[{section}]" in text


def test_named_profiles_are_registered_and_named_after_their_file():
    names = profile_names()
    assert {"default", "perfect", "hard"} <= set(names)
    for name in names:
        assert load_profile(name).name == name


def test_perfect_profile_has_no_noise_and_hard_has_more_than_default():
    perfect, default, hard = load_profile("perfect"), load_profile("default"), load_profile("hard")
    assert perfect.point.sigma_px_at_640x480 == 0 and perfect.box.edge_sigma_fraction == 0
    assert perfect.occlusion.occluder_probability == 0 and perfect.distractor.probability == 0
    assert hard.point.sigma_px_at_640x480 > default.point.sigma_px_at_640x480
    assert hard.distractor.probability > default.distractor.probability
    assert hard.plan.swap_roles_probability > 0


def test_point_sigma_scales_with_the_image_diagonal():
    p = load_profile()
    assert p.point_sigma_px(640, 480) == pytest.approx(8.0)
    assert p.point_sigma_px(1280, 960) == pytest.approx(16.0)
    assert p.point_sigma_px(320, 240) == pytest.approx(4.0)


def test_unknown_profile_name_lists_the_known_ones():
    with pytest.raises(ProfileError, match="unknown simulated-VLM profile 'nope'.*default"):
        load_profile("nope")


def test_profile_file_errors_name_the_file_field_and_value(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[occlusion]\noccluder_probability = 1.5\n')
    with pytest.raises(ProfileError, match=r"bad\.toml: field 'occlusion\.occluder_probability'.*1\.5"):
        load_profile(bad)
    typo = tmp_path / "typo.toml"
    typo.write_text('name = "typo"\n[point]\nsigma = 3\n')
    with pytest.raises(ProfileError, match=r"typo\.toml: field 'point\.sigma'"):
        load_profile(typo)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(ProfileError, match="broken.toml: not valid TOML"):
        load_profile(broken)
    with pytest.raises(ProfileError, match="cannot read"):
        load_profile(tmp_path / "missing.toml")


def test_custom_profile_file_loads_with_defaults_for_missing_sections(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\n[point]\nsigma_px_at_640x480 = 3.0\n[latency]\nenabled = true\nmean_s = 0.5\n')
    p = load_profile(path)
    assert p.point.sigma_px_at_640x480 == 3.0 and p.latency.mean_s == 0.5
    assert p.box.edge_sigma_fraction == 0.10
