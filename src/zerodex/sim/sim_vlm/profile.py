"""Noise profiles of the simulated VLM: what errors it makes and how often, read from TOML.

Named profiles ship as package data in `profiles/<name>.toml`; `load_profile` also reads any path.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from zerodex.sim.sim_vlm.errors import ProfileError

#: Image size at which pixel noise is stated; it scales with the image diagonal.
REFERENCE_WIDTH_PX = 640
REFERENCE_HEIGHT_PX = 480
DEFAULT_PROFILE_NAME = "default"
_PROFILE_PACKAGE = "zerodex.sim.sim_vlm.profiles"


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class PointNoise(_Frozen):
    """Pointing error: isotropic Gaussian on every answered point, independent per view and query."""

    sigma_px_at_640x480: float = Field(8.0, ge=0.0, description="std of each pixel coordinate at 640x480")


class OcclusionModel(_Frozen):
    """What the model answers for a part that is mostly hidden in a view."""

    visible_fraction_threshold: float = Field(0.3, ge=0.0, le=1.0, description="below this the part counts as occluded")
    occluder_probability: float = Field(
        0.6, ge=0.0, le=1.0, description="probability of pointing at whatever surface is seen at the part's projected centre"
    )


class DistractorConfusion(_Frozen):
    """Mistaking the asked object for another object of the same category."""

    probability: float = Field(0.05, ge=0.0, le=1.0, description="per query and object, when a same-category distractor exists")


class BoxNoise(_Frozen):
    """Error on bounding boxes: each edge moves by Gaussian noise proportional to the box size."""

    edge_sigma_fraction: float = Field(0.10, ge=0.0, description="std of each edge as a fraction of the box's extent on its axis")


class RayVoteModel(_Frozen):
    """How the model picks numbered depth candidates along a reference ray."""

    top_m: int = Field(3, ge=1, description="at most this many candidates per view, nearest the noisy visible centre first")


class PlanErrors(_Frozen):
    """Injected mistakes in the multi-view plan (roles and mode)."""

    wrong_mode_probability: float = Field(0.0, ge=0.0, le=1.0, description="answer pick for tool use and vice versa")
    swap_roles_probability: float = Field(
        0.0, ge=0.0, le=1.0, description="swap two named roles (tool/target, or target/destination)"
    )
    wrong_best_view_probability: float = Field(0.0, ge=0.0, le=1.0, description="name a uniformly drawn other view as best")


class LongHorizonErrors(_Frozen):
    """Injected mistakes of the closed loop's plan and verification answers (`sim_vlm.long_horizon`)."""

    false_success_probability: float = Field(
        0.0, ge=0.0, le=1.0, description="a failed attempt judged 'succeeded' (per verification)"
    )
    false_failure_probability: float = Field(
        0.0, ge=0.0, le=1.0, description="a successful attempt judged 'failed' (per verification)"
    )
    missing_step_probability: float = Field(0.0, ge=0.0, le=1.0, description="the plan leaves out one subtask")
    wrong_order_probability: float = Field(0.0, ge=0.0, le=1.0, description="the plan swaps two neighbouring subtasks")


class LatencyModel(_Frozen):
    """Simulated answer time, so that orchestration (concurrency, caps) can be timed; off by default."""

    enabled: bool = False
    mean_s: float = Field(0.0, ge=0.0, description="mean seconds per query")
    jitter_s: float = Field(0.0, ge=0.0, description="half-width of a uniform jitter around the mean, seconds")


class NoiseProfile(_Frozen):
    """A complete, named description of the simulated VLM's errors. See docs/sim-vlm.md."""

    name: str = Field(min_length=1)
    description: str = ""
    point: PointNoise = PointNoise()
    occlusion: OcclusionModel = OcclusionModel()
    distractor: DistractorConfusion = DistractorConfusion()
    box: BoxNoise = BoxNoise()
    ray_vote: RayVoteModel = RayVoteModel()
    plan: PlanErrors = PlanErrors()
    long_horizon: LongHorizonErrors = LongHorizonErrors()
    latency: LatencyModel = LatencyModel()

    def point_sigma_px(self, width: int, height: int) -> float:
        """Point noise std in pixels for an image of this size (scaled with the diagonal from 640x480)."""
        scale = float((width**2 + height**2) ** 0.5) / float((REFERENCE_WIDTH_PX**2 + REFERENCE_HEIGHT_PX**2) ** 0.5)
        return self.point.sigma_px_at_640x480 * scale


def profile_names() -> tuple[str, ...]:
    """Names of the profiles shipped with the package, sorted."""
    root = resources.files(_PROFILE_PACKAGE)
    return tuple(sorted(p.name[: -len(".toml")] for p in root.iterdir() if p.name.endswith(".toml")))


def load_profile(name_or_path: str | Path | NoiseProfile = DEFAULT_PROFILE_NAME) -> NoiseProfile:
    """A shipped profile by name (`"default"`, `"perfect"`, `"hard"`), or a profile TOML file by path."""
    if isinstance(name_or_path, NoiseProfile):
        return name_or_path
    text_name = str(name_or_path)
    if isinstance(name_or_path, Path) or text_name.endswith(".toml"):
        path = Path(name_or_path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ProfileError(f"{path}: cannot read noise profile: {exc.strerror or exc}") from None
        return parse_profile(text, source=str(path))
    if text_name not in profile_names():
        raise ProfileError(f"unknown simulated-VLM profile {text_name!r}; known: {', '.join(profile_names())}")
    text = resources.files(_PROFILE_PACKAGE).joinpath(f"{text_name}.toml").read_text(encoding="utf-8")
    return parse_profile(text, source=f"profiles/{text_name}.toml")


def parse_profile(text: str, source: str = "<string>") -> NoiseProfile:
    """Parse and validate profile TOML text; errors name the source file and the offending field."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{source}: not valid TOML: {exc}") from None
    try:
        return NoiseProfile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "<root>"
        value = first.get("input")
        raise ProfileError(f"{source}: field '{where}': {first['msg']} (got {value!r})") from None
