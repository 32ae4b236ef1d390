"""Shading (paper eq. 2-7) and texturing against NumPy float64 references."""

import dataclasses
import math

import numpy as np
import pytest
import trimesh

from clreflect import Camera, Light, Material, Object, Scene, Texture
from clreflect.reference.truth import shade_points
from clreflect.scene.model import Mesh
from tests.conftest import mesh_from_trimesh, quad_mesh


def exact_surface(scene, tri_id):
    """World point, shading normal, uv, object and smallest barycentric of each pixel's
    triangle, by float64 ray-plane intersection through the pixel centre (Moller-Trumbore)."""
    origins, dirs = scene.camera.primary_rays()
    verts, nrms, uvs, faces, owner = [], [], [], [], []
    base = 0
    for i, o in enumerate(scene.objects):
        verts.append(o.world_positions())
        nrms.append(o.world_normals())
        uvs.append(o.mesh.uvs.astype(float))
        faces.append(o.mesh.faces + base)
        owner.append(np.full(len(o.mesh.faces), i))
        base += len(o.mesh.positions)
    verts, nrms, uvs = np.concatenate(verts), np.concatenate(nrms), np.concatenate(uvs)
    faces, owner = np.concatenate(faces), np.concatenate(owner)
    ids = tri_id.ravel()
    hit = ids >= 0
    f = faces[ids[hit]]
    p0, p1, p2 = verts[f[:, 0]], verts[f[:, 1]], verts[f[:, 2]]
    d = dirs[hit]
    e1, e2 = p1 - p0, p2 - p0
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    tv = origins[hit] - p0
    u = np.einsum("ij,ij->i", tv, pv) / det
    qv = np.cross(tv, e1)
    v = np.einsum("ij,ij->i", d, qv) / det
    b = np.stack([1 - u - v, u, v], -1)[:, :, None]
    points = (b * verts[f]).sum(1)
    normals = (b * nrms[f]).sum(1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return hit, points, normals, (b * uvs[f]).sum(1), owner[ids[hit]], b[:, :, 0].min(1)


def lit_scene(model, texture=None):
    ico = mesh_from_trimesh(trimesh.creation.icosphere(3), "ico")
    if texture is not None:
        # Planar uvs over [-1, 2] (no seam): every wrap and clamp path is taken.
        n = ico.positions / np.linalg.norm(ico.positions, axis=1, keepdims=True)
        uvs = 1.5 * n[:, :2] + 0.5
        ico = Mesh(ico.positions, ico.normals, uvs, ico.faces, "ico")
    box = mesh_from_trimesh(trimesh.creation.box((1.0, 1.0, 1.0)), "box")
    objs = (
        Object(
            ico,
            Material(
                color=(0.8, 0.3, 0.2),
                specular=(0.9, 0.9, 0.9),
                shininess=40,
                specular_model=model,
                color_texture=texture,
            ),
            position=(-0.7, 0, 0),
        ),
        Object(
            box,
            Material(
                color=(0.2, 0.5, 0.9),
                specular=(0.5, 0.5, 0.5),
                shininess=8,
                specular_model=model,
                emissive=(0.35, 0.0, 0.05),
            ),
            position=(0.9, 0, -0.3),
            rotation=(25, 40, 0),
        ),
    )
    lights = (Light((3, 4, 5), (0.9, 0.9, 0.8)), Light((-4, 1, 2), (0.2, 0.3, 0.5)))
    return Scene(Camera((0, 0.5, 4), (0, 0, 0), width=96, height=72, fov_y=50), objs, lights, ambient=(0.1, 0.1, 0.12))


def smooth_texture(wrap):
    """A texture smooth enough that float32 uv rounding stays far below the 1e-4 bound."""
    y, x = np.mgrid[0:16, 0:24] / 8.0
    texels = np.stack([0.5 + 0.4 * np.sin(x), 0.5 + 0.4 * np.cos(y), 0.5 + 0.2 * np.sin(x + y)], -1)
    return Texture(texels, filter="bilinear", wrap=wrap, name=f"smooth {wrap}")


@pytest.mark.parametrize("model, wrap", [("phong", None), ("blinn", None), ("phong", "repeat"), ("blinn", "clamp")])
def test01_shading_matches_float64_equations(renderer, model, wrap):
    scene = lit_scene(model, smooth_texture(wrap) if wrap else None)
    image = renderer.render(scene)
    hit, points, normals, uvs, owner, bary_min = exact_surface(scene, image.tri_id)
    want = np.zeros((hit.sum(), 3))
    for i, o in enumerate(scene.objects):
        sel = owner == i
        want[sel] = shade_points(
            points[sel],
            normals[sel],
            uvs[sel],
            o.material,
            scene.lights,
            scene.ambient,
            np.asarray(scene.camera.position),
        )
    got = image.rgb.reshape(-1, 3)[hit]
    # Snapping lets a grazing silhouette pixel's centre fall just outside its triangle, where
    # extrapolated uvs differ: shading is compared where the centre is inside the triangle.
    inside = bary_min >= 0
    assert inside.sum() > 1500 and inside.mean() > 0.97
    assert np.abs(got - want)[inside].max() <= 1e-4
    # The emissive max is exercised: somewhere the box's red emissive wins over its lighting.
    box = owner == 1
    assert (np.isclose(got[box, 0], 0.35, atol=1e-6)).any()


def test02_specular_models_differ(renderer):
    a = renderer.render(lit_scene("phong")).rgb
    b = renderer.render(lit_scene("blinn")).rgb
    assert np.abs(a - b).max() > 0.05


def texture_quad_scene(texels, filter, wrap="repeat", scale=1):
    """A quad exactly filling a (w*scale) x (h*scale) view, head-on, showing an emissive texture."""
    h, w, _ = texels.shape
    W, H = w * scale, h * scale
    fov = 40.0
    half_h = math.tan(math.radians(fov / 2))
    half_w = half_h * W / H
    quad = quad_mesh([(-half_w, -half_h, -1), (half_w, -half_h, -1), (half_w, half_h, -1), (-half_w, half_h, -1)])
    tex = Texture(texels, filter=filter, wrap=wrap, name="test texture")
    mat = Material(color=(0, 0, 0), emissive_texture=tex)
    return Scene(Camera((0, 0, 0), (0, 0, -1), width=W, height=H, fov_y=fov, near=0.1), (Object(quad, mat),))


def test03_nearest_texture_reproduces_texels_upright(renderer):
    rng = np.random.default_rng(1)
    texels = rng.uniform(0, 1, (6, 8, 3)).astype(np.float32)
    texels[0, 0] = (1, 0, 0)  # top-left of the image file
    image = renderer.render(texture_quad_scene(texels, "nearest", scale=3))
    got = image.rgb[1::3, 1::3]  # the centre pixel of each 3x3 texel block
    assert np.array_equal(got, texels), "not a texel-exact, upright, unmirrored copy"
    assert np.array_equal(image.rgb[0, 0], [1, 0, 0])


def test04_bilinear_texture_within_a_level_of_the_texels(renderer):
    rng = np.random.default_rng(2)
    texels = rng.uniform(0, 1, (6, 8, 3)).astype(np.float32)
    image = renderer.render(texture_quad_scene(texels, "bilinear", scale=1))
    # Pixel centres sit on texel centres: bilinear returns the texel itself.
    assert np.abs(image.rgb - texels).max() <= 1 / 255
    # Between texel centres it interpolates: at 2x, pixel (1, 1)'s centre lies a quarter
    # of the way from texel (0, 0) towards texel (1, 1) on both axes.
    image2 = renderer.render(texture_quad_scene(texels, "bilinear", scale=2))
    t = texels.astype(np.float64)
    want = 0.75 * (0.75 * t[0, 0] + 0.25 * t[0, 1]) + 0.25 * (0.75 * t[1, 0] + 0.25 * t[1, 1])
    assert np.abs(image2.rgb[1, 1] - want).max() <= 1e-5


def test05_texture_wrap_modes(renderer):
    texels = np.zeros((2, 2, 3), np.float32)
    texels[:, 0] = (1, 1, 1)
    # uv beyond [0, 1]: repeat shows the pattern again, clamp stretches the edge texel.
    wide = quad_mesh([(-2, -1, -2), (2, -1, -2), (2, 1, -2), (-2, 1, -2)], uvs=((0, 0), (2, 0), (2, 1), (0, 1)))
    cam = Camera((0, 0, 0), (0, 0, -1), width=8, height=4, fov_y=2 * math.degrees(math.atan(0.5)), near=0.1)
    # Two pixels per texel; u runs over [0, 2].
    for wrap, want_right in (("repeat", [1, 1, 0, 0]), ("clamp", [0, 0, 0, 0])):
        mat = Material(color=(0, 0, 0), emissive_texture=Texture(texels, "nearest", wrap, "t"))
        row = renderer.render(Scene(cam, (Object(wide, mat),))).rgb[2, :, 0]
        assert list(row[:4]) == [1, 1, 0, 0]
        assert list(row[4:]) == want_right, wrap


def bilinear_reference(texels, uv, wrap):
    """Float64 bilinear samples of an (h, w, 3) texture (row 0 at the top) at (n, 2) uvs, with
    the kernels' convention: taps between texel centres, wrap or clamp per texel index."""
    h, w, _ = texels.shape
    u, v = uv[:, 0], uv[:, 1]
    if wrap == "repeat":
        u, v = u - np.floor(u), v - np.floor(v)
    else:
        u, v = np.clip(u, 0, 1), np.clip(v, 0, 1)
    x, y = u * w - 0.5, (1 - v) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def tap(ix, iy):
        ix = ix % w if wrap == "repeat" else np.clip(ix, 0, w - 1)
        iy = iy % h if wrap == "repeat" else np.clip(iy, 0, h - 1)
        return texels[iy, ix].astype(np.float64)

    return (1 - fy) * ((1 - fx) * tap(x0, y0) + fx * tap(x0 + 1, y0)) + fy * (
        (1 - fx) * tap(x0, y0 + 1) + fx * tap(x0 + 1, y0 + 1)
    )


@pytest.mark.parametrize("wrap, size", [("repeat", (6, 8)), ("clamp", (6, 8)), ("repeat", (8, 16))])
def test06_bilinear_texture_matches_float64_at_every_magnification(renderer, wrap, size):
    """Every pixel of a head-on quad against float64 bilinear filtering, uvs turned by 25
    degrees and stretched past [0, 1] so that rows, wraps and clamps vary along each 16-pixel
    run, at magnifications from one to twelve pixels per texel; power-of-two sizes wrap their
    indices by masking, without reducing uv first (common/texture.h)."""
    rng = np.random.default_rng(6)
    texels = rng.uniform(0, 1, (*size, 3)).astype(np.float32)
    angle = math.radians(25)
    turn = 1.3 * np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    corners_st = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    corner_uvs = (corners_st - 0.5) @ turn.T + 0.5
    for scale in (1, 3, 8, 12):
        scene = texture_quad_scene(texels, "bilinear", wrap=wrap, scale=scale)
        quad = scene.objects[0].mesh
        mesh = Mesh(quad.positions, quad.normals, corner_uvs, quad.faces, "turned quad")
        scene = Scene(scene.camera, (Object(mesh, scene.objects[0].material),))
        image = renderer.render(scene)
        H, W = image.rgb.shape[:2]
        py, px = np.mgrid[0:H, 0:W]
        st = np.stack([(px.ravel() + 0.5) / W, 1 - (py.ravel() + 0.5) / H], -1)
        want = bilinear_reference(texels, (st - 0.5) @ turn.T + 0.5, wrap)
        err = np.abs(image.rgb.reshape(-1, 3) - want).max()
        assert err <= 1e-4, f"{scale}x: max error {err:.2e}"


def nearest_reference(texels, uv, wrap):
    """Float64 nearest samples with the kernels' convention: the texel whose area holds uv."""
    h, w, _ = texels.shape
    u, v = uv[:, 0], uv[:, 1]
    u, v = (u - np.floor(u), v - np.floor(v)) if wrap == "repeat" else (np.clip(u, 0, 1), np.clip(v, 0, 1))
    ix, iy = np.floor(u * w).astype(int), np.floor((1 - v) * h).astype(int)
    ix, iy = (ix % w, iy % h) if wrap == "repeat" else (np.clip(ix, 0, w - 1), np.clip(iy, 0, h - 1))
    return texels[iy, ix].astype(np.float64)


@pytest.mark.parametrize(
    "filter, wrap", [("bilinear", "repeat"), ("bilinear", "clamp"), ("nearest", "repeat"), ("nearest", "clamp")]
)
def test07_texel_runs_match_float64(renderer, filter, wrap):
    """Every pixel of an upright quad against float64 filtering: each 16-pixel run follows
    texel rows, so most runs take the texel-run lookups (common/texture.h) and the rest the
    per-lane taps. An odd texture width puts the runs' aligned starts anywhere in a row (runs
    reach into the next row and, for the last row, into the buffer's spare texels); uvs past
    [0, 1] wrap or clamp inside runs; magnifications from 1.1 to 7 pixels per texel."""
    rng = np.random.default_rng(7)
    texels = rng.uniform(0, 1, (7, 13, 3)).astype(np.float32)
    lo, hi = np.array([-0.35, -0.2]), np.array([1.4, 1.25])
    corners_st = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    reference = bilinear_reference if filter == "bilinear" else nearest_reference
    for scale in (2, 4, 12):
        scene = texture_quad_scene(texels, filter, wrap=wrap, scale=scale)
        quad = scene.objects[0].mesh
        mesh = Mesh(quad.positions, quad.normals, lo + corners_st * (hi - lo), quad.faces, "stretched quad")
        scene = Scene(scene.camera, (Object(mesh, scene.objects[0].material),))
        image = renderer.render(scene)
        H, W = image.rgb.shape[:2]
        py, px = np.mgrid[0:H, 0:W]
        st = np.stack([(px.ravel() + 0.5) / W, 1 - (py.ravel() + 0.5) / H], -1)
        want = reference(texels, lo + st * (hi - lo), wrap)
        err = np.abs(image.rgb.reshape(-1, 3) - want)
        if filter == "nearest":
            # A pixel centre within float rounding of a texel edge may pick either texel.
            assert np.mean(err.max(1) > 1e-6) <= 0.01, f"{scale}x: {np.mean(err.max(1) > 1e-6):.3f} differ"
        else:
            assert err.max() <= 1e-4, f"{scale}x: max error {err.max():.2e}"


@pytest.mark.parametrize("model", ["phong", "blinn"])
def test08_two_sided_back_faces_are_lit_with_the_flipped_normal(renderer, model):
    """A two-sided object seen from behind is lit as if its normal faced the eye (paper eq.
    2-7 with -N), against float64; a one-sided one is not drawn from behind at all."""
    tm = trimesh.creation.icosphere(2, radius=0.8)
    # Only the far half of the sphere: the eye sees its inside, the back faces.
    keep = tm.triangles_center[:, 2] < -0.1
    bowl = mesh_from_trimesh(trimesh.Trimesh(tm.vertices, tm.faces[keep], process=False), "bowl")
    material = Material(
        color=(0.7, 0.5, 0.3), specular=(0.6, 0.6, 0.6), shininess=20, specular_model=model, cull="none"
    )
    lights = (Light((0.3, 0.5, 2.5), (0.9, 0.9, 0.8)),)
    camera = Camera((0, 0, 2.5), (0, 0, 0), width=80, height=64, fov_y=45)
    scene = Scene(camera, (Object(bowl, material),), lights, ambient=(0.1, 0.1, 0.1))
    image = renderer.render(scene)
    hit, points, normals, uvs, owner, bary_min = exact_surface(scene, image.tri_id)
    inside = bary_min >= 0
    assert inside.sum() > 1000
    eye = np.asarray(camera.position, float)
    assert (np.einsum("ij,ij->i", normals, eye - points) < 0).mean() > 0.99, "the eye should see back faces"
    want = shade_points(points, -normals, uvs, material, lights, scene.ambient, eye)
    got = image.rgb.reshape(-1, 3)[hit]
    assert np.abs(got - want)[inside].max() <= 1e-4
    one_sided = Scene(camera, (Object(bowl, dataclasses.replace(material, cull="back")),), lights)
    assert (renderer.render(one_sided).tri_id < 0).all()
