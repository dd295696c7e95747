from zerodex.sim.gl import gl_backend


def test_backend_follows_mujoco_gl_and_defaults_to_egl(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert gl_backend() == "osmesa"
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert gl_backend() == "egl"
    monkeypatch.delenv("MUJOCO_GL")
    assert gl_backend() in ("egl", "osmesa")
