"""The llvmpipe peer renders the same image as clreflect (skips only when no GL context exists)."""

import pytest

from clreflect.bench.harness import psnr
from clreflect.bench.peer import GLPeer, PeerUnavailable, create_context
from clreflect.scene.model import SceneError
from clreflect.scenes import mirror as mirror_scenes

# Measured at 96 x 72: 40-45 dB; what differs are silhouette pixels (GL's and our tie rules).
MIN_PSNR_DB = 35.0
# The native mode's 8-bit cube faces and textures and GL's own seam filter add to that.
MIN_NATIVE_PSNR_DB = 33.0  # measured at 96 x 72: 39.8-44.3 dB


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


@pytest.mark.parametrize("method", ["classic", "paper", "sphere", "box", "depth"])
def test04_native_peer_agrees_with_clreflect(renderer, gl_context, method):
    """The GL user's version (cube map rendered into face by face, seamless hardware filtering)
    renders the same picture within the 8-bit faces' and textures' rounding."""
    scene = mirror_scenes.mirror_sphere(32, method, width=96, height=72)
    peer = GLPeer(scene, ctx=gl_context, mode="native")
    assert peer.describe()["mode"] == "native"
    assert psnr(renderer.render(scene).srgb, peer.render()) >= MIN_NATIVE_PSNR_DB


def test05_native_peer_lit_textured_scene_agrees(renderer, gl_context):
    scene = mirror_scenes.reflectivity_spheres(16, "box", width=96, height=48)
    peer = GLPeer(scene, ctx=gl_context, mode="native")
    assert psnr(renderer.render(scene).srgb, peer.render()) >= MIN_NATIVE_PSNR_DB


def test06_unknown_peer_mode_is_one_clear_error(gl_context):
    scene = mirror_scenes.mirror_sphere(16, "box", width=16, height=12)
    with pytest.raises(SceneError, match="mode"):
        GLPeer(scene, ctx=gl_context, mode="fast")


def test07_bench_runs_both_modes_and_judges_against_the_faster(renderer, gl_context):
    from clreflect.bench import format_report, run_bench

    scene = mirror_scenes.mirror_sphere(16, "box", width=64, height=48)
    report = run_bench(scene, device=renderer.device, min_time=0.0, warmup=1, min_frames=2, roofline=False, peer=True)
    peer = report["peer"]
    assert set(peer["modes"]) == {"atlas", "native"}
    fastest = min(m["wall_ms"]["median"] for m in peer["modes"].values())
    assert peer["wall_ms"]["median"] == fastest and peer["ratio"] == peer["modes"][peer["mode"]]["ratio"]
    assert all(m["psnr_db"] >= MIN_NATIVE_PSNR_DB for m in peer["modes"].values())
    text = format_report(report)
    assert "native" in text and "atlas" in text and "judged against the faster" in text
