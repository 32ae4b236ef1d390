"""Texture filtering in mip chains (texture_filter "trilinear", "anisotropic", common/texture.h):
the host's mip chains against an independent float64 box filter, the chain layout the kernel indexes, the
kernel's lookups on a minified floor against a NumPy restatement with uv derivatives taken by
finite differences of exact ray hits, and the error against the box-filtered truth."""

import dataclasses

import numpy as np
import pytest

from clreflect import Camera, Material, Object, Renderer, Scene
from clreflect.host import layout
from clreflect.reference import accuracy, mipmap
from clreflect.reference.truth import render_truth
from clreflect.scene.model import TEXTURE_ANISO, Texture

from ..conftest import quad_mesh

SIZES = ((64, 64), (40, 24), (1, 9), (5, 3), (37, 1))


def noise_texture(h, w, seed=3, wrap="repeat"):
    rng = np.random.default_rng(seed)
    return Texture(rng.uniform(0, 1, (h, w, 3)).astype(np.float32), wrap=wrap, name=f"noise{h}x{w}")


@pytest.fixture(scope="module")
def trilinear(renderer_with):
    return renderer_with(texture_filter="trilinear")


@pytest.fixture(scope="module")
def anisotropic(renderer_with):
    return renderer_with(texture_filter="anisotropic")


@pytest.mark.parametrize("size", SIZES)
def test01_chain_is_the_box_filter_of_each_level(size):
    tex = noise_texture(*size)
    host = layout.texture_mip_chain(tex)
    ref = mipmap.mip_chain(tex)[1:]
    assert [lv.shape for lv in host] == [lv.shape for lv in ref]
    assert host[-1].shape[:2] == (1, 1)
    for got, want in zip(host, ref):
        np.testing.assert_allclose(got, want, atol=2e-6)
    # Every level keeps the mean (a box filter, nothing lost at odd sides).
    np.testing.assert_allclose(host[-1][0, 0], tex.texels.reshape(-1, 3).mean(0), atol=2e-6)
    if size[0] % 2 == 0 and size[1] % 2 == 0:
        t = tex.texels
        np.testing.assert_allclose(
            host[0], (t[0::2, 0::2] + t[1::2, 0::2] + t[0::2, 1::2] + t[1::2, 1::2]) / 4, atol=1e-6
        )


def test02_each_chain_lies_in_its_texture_span_where_the_kernel_looks():
    textures = [noise_texture(h, w, seed=k) for k, (h, w) in enumerate(SIZES)]
    objects = tuple(
        Object(quad_mesh([(k, 0, 0), (k + 1, 0, 0), (k + 1, 1, 0), (k, 1, 0)]), Material(color_texture=t))
        for k, t in enumerate(textures)
    )
    packed = layout.pack_scene(Scene(Camera((0, 0, 5), (0, 0, 0)), objects))
    table = packed.tex_mips
    assert table.shape == packed.texels.shape
    for (first, w, h, _), tex in zip(packed.tex_table, packed.textures):
        # common/texture.h's texture_level, restated: level l >= 1 follows levels 1..l-1.
        offset = int(first)
        for level in layout.texture_mip_chain(tex):
            lh, lw = level.shape[:2]
            assert (lh, lw) == (max(h >> 1, 1), max(w >> 1, 1))
            np.testing.assert_array_equal(table[offset : offset + lh * lw, :3], level.reshape(-1, 3))
            offset += lh * lw
            h, w = lh, lw
        assert offset <= first + tex.texels.shape[0] * tex.texels.shape[1]


def floor_scene(tex, repeats=6.0, width=96, height=64):
    """A floor quad (y = 0) seen at a grazing angle, its texture repeated `repeats` times, the
    texture as its emissive colour (no lights): each pixel is the texture's filtered value."""
    corners = [(-4, 0, 4), (4, 0, 4), (4, 0, -12), (-4, 0, -12)]
    uvs = [(0, 0), (repeats, 0), (repeats, 2 * repeats), (0, 2 * repeats)]
    floor = Object(quad_mesh(corners, uvs), Material(color=(0, 0, 0), emissive_texture=tex), name="floor")
    cam = Camera(position=(0.3, 1.0, 3.5), target=(0, 0, -4), width=width, height=height, fov_y=60)
    return Scene(cam, (floor,))


def floor_uv(scene, px, py):
    """uv of the floor at pixel coordinates (px, py) (pixel centres at + 0.5), float64."""
    cam = scene.camera
    nx = 2 * px / cam.width - 1
    ny = 1 - 2 * py / cam.height
    inv = np.linalg.inv(np.asarray(cam.clip_from_world, np.float64))
    near = np.stack([nx, ny, -np.ones_like(nx), np.ones_like(nx)], -1) @ inv.T
    far = np.stack([nx, ny, np.ones_like(nx), np.ones_like(nx)], -1) @ inv.T
    a, b = near[..., :3] / near[..., 3:], far[..., :3] / far[..., 3:]
    t = a[..., 1] / (a[..., 1] - b[..., 1])
    hit = a + (b - a) * t[..., None]
    # The quad's uv is affine in x and z: u = (x + 4) / 8 r, v = (4 - z) / 16 (2 r).
    r = 6.0
    return np.stack([(hit[..., 0] + 4) / 8 * r, (4 - hit[..., 2]) / 16 * 2 * r], -1)


@pytest.mark.parametrize("size", ((64, 64), (40, 24)))
@pytest.mark.parametrize("mode", ("trilinear", "anisotropic"))
def test03_the_kernel_matches_the_numpy_lookup(trilinear, anisotropic, size, mode):
    tex = noise_texture(*size)
    scene = floor_scene(tex)
    image = {"trilinear": trilinear, "anisotropic": anisotropic}[mode].render(scene)
    cam = scene.camera
    jj, ii = np.mgrid[0 : cam.height, 0 : cam.width].astype(np.float64)
    cx, cy = ii + 0.5, jj + 0.5
    uv = floor_uv(scene, cx, cy)
    h = 1e-3
    grad_x = (floor_uv(scene, cx + h, cy) - floor_uv(scene, cx - h, cy)) / (2 * h)
    grad_y = (floor_uv(scene, cx, cy + h) - floor_uv(scene, cx, cy - h)) / (2 * h)
    chain = mipmap.mip_chain(tex)
    floor = image.tri_id >= 0
    if mode == "trilinear":
        scale = np.array([size[1], size[0]], np.float64)
        rho2 = np.maximum((((grad_x * scale) ** 2).sum(-1)), (((grad_y * scale) ** 2).sum(-1)))
        lod = mipmap.texture_lod(rho2, len(chain))
        assert lod[floor].min() < 1.0 and lod[floor].max() > 3.0
        want = mipmap.sample_trilinear(tex, uv.reshape(-1, 2), lod.reshape(-1), chain)
    else:
        want = mipmap.sample_anisotropic(
            tex, uv.reshape(-1, 2), grad_x.reshape(-1, 2), grad_y.reshape(-1, 2), TEXTURE_ANISO, chain
        )
    want = want.reshape(cam.height, cam.width, 3)
    assert floor.mean() > 0.45
    diff = np.abs(image.rgb - want)[floor]
    assert diff.mean() < 3e-4 and np.quantile(diff, 0.999) < 5e-3, (diff.mean(), diff.max())


def test04_filtered_textures_come_closer_to_the_box_truth(renderer, trilinear, anisotropic):
    scene = floor_scene(noise_texture(64, 64), width=64, height=48)
    truth = render_truth(scene, samples=4)
    mae = {
        name: accuracy.image_error(r.render(scene).rgb, truth)["all"]["mae"]
        for name, r in (("bilinear", renderer), ("trilinear", trilinear), ("anisotropic", anisotropic))
    }
    assert mae["trilinear"] < 0.6 * mae["bilinear"], mae
    assert mae["anisotropic"] < mae["trilinear"], mae


def test05_the_scene_asks_for_its_texture_filter(renderer, trilinear):
    scene = floor_scene(noise_texture(40, 24), width=48, height=32)
    own = Renderer(renderer.device)
    got = own.render(dataclasses.replace(scene, texture_filter="trilinear")).rgb
    np.testing.assert_array_equal(got, trilinear.render(scene).rgb)
    assert own.pipeline.settings.texture_filter == "trilinear" and own.settings.texture_filter == "bilinear"


def test06_the_command_line_replaces_the_scene_files_filter(tmp_path):
    from PIL import Image

    from clreflect.cli import main

    rng = np.random.default_rng(4)
    Image.fromarray(rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)).save(tmp_path / "noise.png")
    path = tmp_path / "floor.toml"
    path.write_text(
        'texture_filter = "anisotropic"\n'
        "[camera]\nposition = [0, 1, 4]\ntarget = [0, 0, -4]\nwidth = 48\nheight = 32\n"
        "[[lights]]\nposition = [0, 3, 0]\n"
        '[[objects]]\nprimitive = "plane"\nsize = [8.0, 16.0]\ncolor_texture = "noise.png"\n'
    )
    filtered, plain = tmp_path / "filtered.npy", tmp_path / "plain.npy"
    assert main(["render", str(path), "-o", str(filtered)]) == 0
    assert main(["render", str(path), "-o", str(plain), "--texture-filter", "bilinear"]) == 0
    assert not np.array_equal(np.load(filtered), np.load(plain))
