import os
import subprocess
import sys

SCRIPT = """
import os
import zerodex.cli
import mujoco
model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
with mujoco.Renderer(model, 16, 16) as renderer:
    renderer.update_scene(mujoco.MjData(model))
    image = renderer.render()
print(os.environ["MUJOCO_GL"], image.shape)
"""


def test_the_command_line_renders_offscreen_without_mujoco_gl_set():
    # `zerodex grasp generate` draws with mujoco.Renderer, which needs MUJOCO_GL before mujoco is imported.
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    backend, shape = out.stdout.split(maxsplit=1)
    assert backend in ("egl", "osmesa")
    assert shape.strip() == "(16, 16, 3)"


def test_a_chosen_backend_is_kept():
    env = dict(os.environ, MUJOCO_GL="osmesa")
    env.pop("PYOPENGL_PLATFORM", None)
    out = subprocess.run([sys.executable, "-c", "import os, zerodex.cli; print(os.environ['MUJOCO_GL'], os.environ['PYOPENGL_PLATFORM'])"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["osmesa", "osmesa"]
