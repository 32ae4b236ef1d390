"""Object transforms: mirroring flips the winding, normals follow the inverse transpose (also
for non-uniform scales), and transforms or coordinates that float32 cannot carry are refused
with one line, like the near-plane limit. The property test takes its example count from the
hypothesis profile (tests/conftest.py)."""

import re

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from clreflect import Camera, Light, Material, Object, Scene
from clreflect.reference.truth import render_truth
from clreflect.scene import model as scene_model
from clreflect.scene import primitives
from clreflect.scene.model import Mesh, SceneError

SPHERE = primitives.sphere(1.0, 32, 16)
CAMERA = Camera((0.3, 0.4, 4.0), (0, 0, 0), width=64, height=48, fov_y=45)
LIGHTS = (Light((2, 3, 4)),)


def lit(obj):
    return Scene(CAMERA, (obj,), LIGHTS, ambient=(0.05, 0.05, 0.05))


@pytest.mark.parametrize("scale", [(-1, 1, 1), (1, -1, 1), (1, 1, -1), (-1, -1, -1), (-1.6, 0.7, 1.2)])
def test01_mirrored_objects_render_like_the_float64_truth(renderer, scale):
    """A negative determinant turns counter-clockwise faces clockwise: without flipping the
    winding, back-face culling removes the front half and the normals point inwards."""
    scene = lit(
        Object(SPHERE, Material(color=(0.8, 0.6, 0.4), specular=(0.3, 0.3, 0.3)), scale=scale, rotation=(10, 25, 0))
    )
    image = renderer.render(scene)
    truth = render_truth(scene, max_bounces=0)
    hit = truth.tri_id >= 0
    assert ((image.tri_id >= 0) == hit).mean() > 0.99
    assert np.abs(image.rgb[hit] - truth.rgb[hit]).mean() < 0.01
    # The front hemisphere is seen, as for the same ellipsoid without the mirror.
    plain = renderer.render(
        lit(
            Object(
                SPHERE,
                Material(color=(0.8, 0.6, 0.4), specular=(0.3, 0.3, 0.3)),
                scale=tuple(abs(s) for s in scale),
                rotation=(10, 25, 0),
            )
        )
    )
    assert abs(image.rgb.mean() - plain.rgb.mean()) < 0.02 * plain.rgb.mean()


def test02_mirrored_faces_and_normals_face_outwards():
    for scale in ((-1, 1, 1), (-2, 0.5, 3), (1, -1, -1)):
        obj = Object(SPHERE, scale=scale)
        p = obj.world_positions()
        n = obj.world_normals()
        # Analytic ellipsoid normal at p: grad(sum (p_i / s_i)^2) ~ p / s^2, float64.
        analytic = p / np.square(scale)
        analytic /= np.linalg.norm(analytic, axis=1, keepdims=True)
        assert np.einsum("ij,ij->i", n, analytic).min() > 0.995
        f = obj.world_faces()
        cross = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
        centre = p[f].mean(1)
        assert (np.einsum("ij,ij->i", cross, centre) > 0).mean() > 0.99  # counter-clockwise from outside
    assert not Object(SPHERE, scale=(-1, -1, 1)).mirrors
    assert Object(SPHERE, scale=(-1, -1, -1)).mirrors


def test03_normal_matrix_stays_in_float32_range_for_extreme_uniform_and_moderate_ratios():
    for scale in ((1e-20, 1e-20, 1e-20), (1e15, 1e15, 1e15), (1e-9, 1.0, 1.0), (1e9, 1.0, -1.0)):
        m = Object(SPHERE, scale=scale).normal_from_model
        assert np.isfinite(m.astype(np.float32)).all() and np.abs(m).max() == pytest.approx(1.0)


def test04_axis_scales_too_far_apart_are_refused():
    with pytest.raises(
        SceneError,
        match=r"^ball\.scale: axis scales \(1e-20, 1\.0, 1\.0\) differ by a factor of "
        r"1e\+20, more than 1e\+18: float32 normals would lose their length",
    ):
        Object(SPHERE, scale=(1e-20, 1, 1), name="ball")
    Object(SPHERE, scale=(scene_model.MIN_AXIS_SCALE_RATIO * 2, 1, 1))


def test05_vertices_past_the_float32_clip_range_are_refused_with_the_reach(renderer):
    def far_scene(k, **kw):
        cam = Camera((0, 0, 4 * k), (0, 0, 0), width=32, height=24, near=0.5 * k, far=100 * k)
        return Scene(cam, (Object(SPHERE, scale=k, name="ball"),), (Light((2 * k, 3 * k, 4 * k)),), **kw)

    # 1e10 units is inside the limit and renders like the unit scene.
    unit, far = renderer.render(far_scene(1.0)), renderer.render(far_scene(1e10))
    assert (unit.tri_id == far.tri_id).mean() > 0.99 and (far.tri_id >= 0).sum() > 50
    for k in (1e13, 1e15, 1e20):
        with pytest.raises(SceneError, match=r"^ball(\.scale)?: vertices reach [0-9.e+]+ .*units"):
            far_scene(k)
    with pytest.raises(
        SceneError, match=re.escape(f"more than the float32 limit of {scene_model.MAX_CLIP_COORDINATE:g}")
    ):
        far_scene(1e13)
    reach, name = scene_model.clip_coordinate_reach(far_scene(1e10))
    assert name == "ball" and 4e10 < reach < 6e10


def test06_mesh_checks_face_indices_before_the_int32_cast():
    pos, nrm, uvs = np.eye(3), np.tile((0, 0, 1.0), (3, 1)), np.zeros((3, 2))
    for faces, message in (
        ([[0, 1, 2**32 + 1]], r"index 4294967297 out of range \[0, 3\)"),
        ([[0, 1, 1.7]], r"index 1\.7 is not an integer"),
        ([[0, 1, -1]], r"index -1 out of range"),
        ([[0, 1, float("nan")]], r"index nan is not an integer"),
        ([["a", "b", "c"]], r"expected an array of numbers"),
    ):
        with pytest.raises(SceneError, match=f"^tri\\.faces: {message}"):
            Mesh(pos, nrm, uvs, faces, "tri")
    assert Mesh(pos, nrm, uvs, [[0.0, 1.0, 2.0]], "tri").faces.dtype == np.int32


def test07_coordinates_beyond_float32_are_named_by_value_not_as_nan():
    nrm, uvs = np.tile((0, 0, 1.0), (3, 1)), np.zeros((3, 2))
    with pytest.raises(SceneError, match=r"^tri\.positions: value 1e\+39 exceeds the float32 range"):
        Mesh([[0, 0, 0], [1e39, 0, 0], [0, 1, 0]], nrm, uvs, [[0, 1, 2]], "tri")
    with pytest.raises(SceneError, match=r"^tri\.positions: contains NaN or Inf$"):
        Mesh([[0, 0, 0], [np.inf, 0, 0], [0, 1, 0]], nrm, uvs, [[0, 1, 2]], "tri")


# ---- property test: random transforms, mirrored and extreme ones included ----------------

SCALES = st.one_of(
    st.floats(0.2, 3.0), st.floats(-3.0, -0.2), st.sampled_from([1e-30, 1e-20, 1e-9, 1e9, 1e13, 1e20, -1e-20, -1e13])
)


def centre_in_triangle(scene, tri, i, j, tolerance_px=0.05) -> bool:
    """Whether pixel (i, j)'s centre lies in triangle `tri` of the scene's only object, or within
    `tolerance_px` of it (snapping moves vertices up to 1/32 px), in float64 screen space."""
    obj, cam = scene.objects[0], scene.camera
    p = obj.world_positions()[obj.world_faces()[tri]]
    clip = np.c_[p, np.ones(3)] @ cam.clip_from_world.T
    s = np.c_[(clip[:, 0] / clip[:, 3] * 0.5 + 0.5) * cam.width, (0.5 - clip[:, 1] / clip[:, 3] * 0.5) * cam.height]
    q = np.array([i + 0.5, j + 0.5])
    area = (s[1, 0] - s[0, 0]) * (s[2, 1] - s[0, 1]) - (s[2, 0] - s[0, 0]) * (s[1, 1] - s[0, 1])
    for a, b in ((0, 1), (1, 2), (2, 0)):
        edge = s[b] - s[a]
        side = (edge[0] * (q[1] - s[a, 1]) - edge[1] * (q[0] - s[a, 0])) * np.sign(area)
        if side < -tolerance_px * np.hypot(*edge):
            return False
    return True


@given(
    scale=st.tuples(SCALES, SCALES, SCALES),
    rotation=st.tuples(*[st.floats(-180, 180)] * 3),
    position=st.tuples(*[st.floats(-0.5, 0.5)] * 3),
    box=st.booleans(),
    cull=st.sampled_from(["back", "none"]),
)
def test08_random_transforms_render_like_the_float64_truth_or_fail_in_one_line(
    renderer, scale, rotation, position, box, cull
):
    mesh = primitives.box(1.2) if box else primitives.sphere(0.8, 16, 8)
    try:
        obj = Object(
            mesh,
            Material(color=(0.7, 0.5, 0.3), cull=cull),
            position=position,
            rotation=rotation,
            scale=scale,
            name="thing",
        )
        extent = float(np.abs(obj.world_positions()).max())
        cam = Camera(
            (0.0, 0.0, 3.0 * extent + 2.0), (0, 0, 0), width=32, height=24, fov_y=50, near=0.5, far=10.0 * extent + 10.0
        )
        scene = Scene(cam, (obj,), LIGHTS, ambient=(0.1, 0.1, 0.1))
    except SceneError as exc:
        message = str(exc)
        assert message.startswith(("thing", "camera", "scene")) and "\n" not in message, message
        event("refused: " + message.split(":")[1].strip().split(" ")[0])
        return
    image = renderer.render(scene)
    assert np.isfinite(image.rgb).all()
    if min(map(abs, scale)) < 1e-3 * max(map(abs, scale)):
        event("rendered, thinner than the reference resolves")
        return  # thinner than the reference's own (float32 embree) ray queries resolve
    event("rendered and compared" + (", mirrored" if obj.mirrors else ""))
    truth = render_truth(scene, max_bounces=0)
    # Snapping moves vertices by up to 1/32 pixel, so pixel centres that close to the
    # silhouette may go either way: coverage may differ only on the truth's silhouette band
    # (pixels whose 3 x 3 neighbourhood holds both hits and misses).
    hit = np.pad(truth.tri_id >= 0, 1, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(hit, (3, 3))
    band = windows.any(axis=(2, 3)) & ~windows.all(axis=(2, 3))
    differ = ((image.tri_id >= 0) != (truth.tri_id >= 0)) & ~band
    # Off the band, the reference's ray queries can slip between triangles meeting at a vertex
    # on the ray: there the drawn triangle must contain the pixel centre in float64.
    for j, i in np.argwhere(differ):
        assert image.tri_id[j, i] >= 0, f"pixel {(j, i)} missing inside the silhouette"
        assert centre_in_triangle(scene, image.tri_id[j, i], i, j), f"pixel {(j, i)} drawn outside its triangle"
    same = (image.tri_id == truth.tri_id) & (truth.tri_id >= 0)
    if same.any():
        assert np.abs(image.rgb[same] - truth.rgb[same]).mean() < 0.01
