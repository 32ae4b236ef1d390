"""The llvmpipe peer renders the same image as clreflect (skips only when no GL context exists)."""

import pytest

from clreflect.scenes import mirror as mirror_scenes
from clreflect.bench.harness import psnr
from clreflect.bench.peer import GLPeer, PeerUnavailable, create_context
from clreflect.scene.model import SceneError

# Measured at 96 x 72: 40-45 dB; what differs are silhouette pixels (GL's and our tie rules).
MIN_PSNR_DB = 35.0


@pytest.fixture(scope="module")
def gl_context():
    try:
        return create_context()
    except PeerUnavailable as exc:
        pytest.skip(f"no OpenGL context: {exc}")


@pytest.mark.parametrize("method", ["classic", "paper", "sphere", "box", "depth"])
def test01_peer_agrees_with_clreflect(renderer, gl_context, method):
    scene = mirror_scenes.mirror_sphere(32, method, width=96, height=72)
    ours = renderer.render(scene).srgb
    theirs = GLPeer(scene, ctx=gl_context).render()
    assert theirs.shape == ours.shape
    assert psnr(ours, theirs) >= MIN_PSNR_DB


def test02_lit_textured_scene_agrees(renderer, gl_context):
    scene = mirror_scenes.reflectivity_spheres(16, "box", width=96, height=48)
    assert psnr(renderer.render(scene).srgb, GLPeer(scene, ctx=gl_context).render()) >= MIN_PSNR_DB


def test03_environment_scenes_are_refused(gl_context):
    import dataclasses

    import numpy as np

    from clreflect.scene.model import Environment

    scene = mirror_scenes.mirror_sphere(16, "box", width=16, height=12)
    scene = dataclasses.replace(scene, environment=Environment(np.zeros((6, 4, 4, 3), np.float32)))
    with pytest.raises(SceneError, match="environment"):
        GLPeer(scene, ctx=gl_context)
