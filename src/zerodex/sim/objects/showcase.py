"""A contact sheet of the object library: every category on a plane, rendered offscreen, labelled.

Used to look at the library as a whole (docs/img/object_library.png) and to spot objects that
do not look like the real thing.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from zerodex.sim.objects.mujoco_spec import add_object_to_spec
from zerodex.sim.objects.registry import (
    GROUPS,
    build_object,
    category_info,
    list_categories,
)

_FOVY_DEG = 30.0
DEFAULT_COLS = 8
DEFAULT_SPACING_M = 0.42
ROW_STRETCH = 1.25


def showcase_categories() -> list[str]:
    """Every category, grouped (trash, containers, kitchen, ...) and sorted by name within a group."""
    return sorted(list_categories(), key=lambda c: (GROUPS.index(category_info(c).group), c))


def showcase_layout(categories: list[str], cols: int, spacing_m: float) -> list[tuple[float, float]]:
    """World (x, y) of each category's object: row-major grid centred on the origin, first row at +y.

    Rows are ROW_STRETCH times further apart than columns, leaving room for the labels.
    """
    rows = math.ceil(len(categories) / cols)
    out = []
    for k in range(len(categories)):
        r, c = divmod(k, cols)
        out.append(((c - (cols - 1) / 2) * spacing_m, ((rows - 1) / 2 - r) * spacing_m * ROW_STRETCH))
    return out


def showcase_spec(categories: list[str] | None = None, seed: int = 0, cols: int = DEFAULT_COLS, spacing_m: float = DEFAULT_SPACING_M,
                  width: int = 1400, height: int = 760, elevation_deg: float = 60.0) -> mujoco.MjSpec:
    """A world with one fixed object per category in a grid on a plane and a camera 'showcase'.

    The camera looks at the origin from -y, `elevation_deg` above the horizon, at a distance
    that frames the grid with a 30 degree vertical field of view.
    """
    cats = showcase_categories() if categories is None else list(categories)
    cols = min(cols, len(cats))
    xy = showcase_layout(cats, cols, spacing_m)
    rows = math.ceil(len(cats) / cols)
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     width=64, height=64, rgb1=[0.80, 0.78, 0.74], rgb2=[0.74, 0.72, 0.68])
    spec.add_material(name="grid", textures=["", "grid"], texrepeat=[24, 24])
    half = 0.5 * spacing_m * max(cols, rows) + 1.0
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[half, half, 0.05], material="grid")
    spec.worldbody.add_light(pos=[0.0, -1.0, 4.0], dir=[0.0, 0.25, -1.0], diffuse=[0.55, 0.55, 0.55], castshadow=False)
    rng = np.random.default_rng(seed)
    for cat, (x, y) in zip(cats, xy):
        obj = build_object(cat, f"{cat}_0", rng=rng)
        cx, cy = obj.bounds_obj()[:, :2].mean(axis=0)  # centre the footprint, not the origin, in its cell
        add_object_to_spec(spec.worldbody, obj, (x - cx, y - cy, obj.rest_height_m), free=False)
    e = math.radians(elevation_deg)
    span_x, span_y = cols * spacing_m, rows * spacing_m * ROW_STRETCH
    t = math.tan(math.radians(_FOVY_DEG) / 2)
    dist = max(span_y * math.sin(e) / (2 * t), span_x * height / width / (2 * t)) * 1.05 + 0.3
    spec.worldbody.add_camera(
        name="showcase", pos=[0.0, -dist * math.cos(e), dist * math.sin(e)], fovy=_FOVY_DEG,
        xyaxes=[1.0, 0.0, 0.0, 0.0, math.sin(e), math.cos(e)],
    )
    return spec


def render_showcase(width: int = 1400, height: int = 760, seed: int = 0, categories: list[str] | None = None,
                    labels: bool = True) -> np.ndarray:
    """(height, width, 3) uint8 RGB image of `showcase_spec`, each object labelled with its category."""
    cats = showcase_categories() if categories is None else list(categories)
    spec = showcase_spec(cats, seed, width=width, height=height)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera="showcase")
        rgb = renderer.render().copy()
    if not labels:
        return rgb
    xy = showcase_layout(cats, min(DEFAULT_COLS, len(cats)), DEFAULT_SPACING_M)
    cam = model.camera("showcase").id
    pos, R = data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3)
    f_px = 0.5 * height / math.tan(math.radians(_FOVY_DEG) / 2)
    image = Image.fromarray(rgb)
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default(size=max(10, height // 50))
    for cat in cats:
        front = np.array([*xy[cats.index(cat)], 0.0]) + [0.0, -0.18, 0.0]  # a label spot in front of the cell
        p_cam = R.T @ (front - pos)  # MuJoCo camera frame: x right, y up, looking along -z
        u = 0.5 * width + f_px * p_cam[0] / -p_cam[2]
        v = 0.5 * height - f_px * p_cam[1] / -p_cam[2]
        draw.text((u, v), cat, fill=(20, 20, 20), font=font, anchor="mt")
    return np.asarray(image)


def save_showcase_png(path, width: int = 1400, height: int = 760, seed: int = 0) -> None:
    """Render the labelled library grid and write it as an optimized PNG (atomically)."""
    import io

    from zerodex.atomic import write_bytes_atomic

    buf = io.BytesIO()
    Image.fromarray(render_showcase(width, height, seed)).save(buf, format="PNG", optimize=True)
    write_bytes_atomic(path, buf.getvalue())


if __name__ == "__main__":  # regenerate the docs picture: python -m zerodex.sim.objects.showcase OUT.png
    import sys

    save_showcase_png(sys.argv[1] if len(sys.argv) > 1 else "docs/img/object_library.png")
    print(sys.argv[1] if len(sys.argv) > 1 else "docs/img/object_library.png")
