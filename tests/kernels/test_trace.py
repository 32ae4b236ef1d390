"""The BVH build (bvh.cl) and the traversal (trace.cl) against independent references: the
radix sort against NumPy's stable argsort, the boxes against NumPy, the nearest hits against
embree (trimesh's intersector) and a float64 ray-triangle test, on random rays through a convex
mesh, a concave one and a soup of random triangles."""

import numpy as np
import pytest
import trimesh

from clreflect.host.raytrace import RayTracer
from clreflect.settings import RenderSettings

ray_pyembree = pytest.importorskip("trimesh.ray.ray_pyembree", reason="the [reference] extra brings embreex")


def soup(seed=3):
    """An icosphere (convex), a torus (concave) and 300 random triangles, in one world."""
    rng = np.random.default_rng(seed)
    parts = [
        trimesh.creation.icosphere(3, radius=1.0),
        trimesh.creation.torus(1.2, 0.4, major_sections=48, minor_sections=24).apply_translation((2.5, 0.3, -0.5)),
    ]
    centres = rng.uniform(-4, 4, (300, 1, 3))
    corners = centres + rng.normal(0, 0.4, (300, 3, 3))
    parts.append(trimesh.Trimesh(corners.reshape(-1, 3), np.arange(900).reshape(-1, 3), process=False))
    mesh = trimesh.util.concatenate(parts)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def random_rays(n, seed=5):
    rng = np.random.default_rng(seed)
    origins = rng.uniform(-6, 6, (n, 3))
    # Half aimed at the objects, half anywhere.
    targets = rng.uniform(-2, 3, (n, 3))
    dirs = np.where(np.arange(n)[:, None] % 2 == 0, targets - origins, rng.normal(size=(n, 3)))
    return origins, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def exact_hit(positions, faces, tri, o, d):
    """float64 t and barycentrics (b0, b1, b2) of rays o + t d on triangles tri (Moller-Trumbore)."""
    v = positions[faces[tri]]
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    s = o - v[:, 0]
    q = np.cross(s, e1)
    u = np.einsum("ij,ij->i", s, p) / det
    w = np.einsum("ij,ij->i", d, q) / det
    t = np.einsum("ij,ij->i", e2, q) / det
    return t, np.stack([1 - u - w, u, w], 1)


@pytest.fixture(scope="module")
def built(renderer):
    positions, faces = soup()
    tracer = RayTracer(renderer.device, RenderSettings(wg_bvh=16, radix_run=4))
    tracer.build(positions, faces)
    return tracer, positions, faces


def morton_codes(positions, faces):
    """float64 30-bit Morton codes of the triangles' centroids in the vertices' box (bvh.cl's
    quantization: 1024 steps per axis, x in the highest bits)."""
    lo, hi = positions.min(0), positions.max(0)
    cells = np.clip((positions[faces].mean(1) - lo) * (1023 / (hi - lo)), 0, 1023).astype(np.int64)
    code = np.zeros(len(faces), np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + 2 - axis)
    return code


def sorted_build(tracer):
    n = tracer.num_tris
    return tracer.read("bvh_keys", np.uint32, n), tracer.read("bvh_values", np.int32, n)


def test_keys_are_sorted_and_every_triangle_is_in_one_leaf(built):
    tracer, positions, faces = built
    keys, values = sorted_build(tracer)
    assert np.all(keys[:-1] <= keys[1:])
    assert sorted(values) == list(range(len(faces)))
    # The device's codes equal float64 ones but where a centroid is within rounding of a cell edge.
    assert np.mean(keys == morton_codes(positions, faces)[values]) > 0.999
    live = -(-len(faces) // tracer.settings.bvh_leaf) * tracer.settings.bvh_leaf
    ids = tracer.read("bvh_tri_id", np.int32, tracer.num_keys)[:live]
    np.testing.assert_array_equal(ids[: len(faces)], values)
    assert np.all(ids[len(faces) :] == -1)
    tri_v = tracer.read("bvh_tri_v", np.float32, (tracer.num_keys, 3, 4))[:live]
    np.testing.assert_allclose(tri_v[: len(faces), :, :3], positions[faces[values]], rtol=1e-6, atol=1e-6)
    assert np.all(tri_v[len(faces) :, 1, 3] == 0)  # padding slots: no triangle


@pytest.mark.parametrize(
    "knobs",
    [dict(), dict(wg_bvh=16, radix_run=4), dict(wg_bvh=4, radix_run=1, radix_bits=4), dict(radix_bits=3)],
    ids=["default", "small groups", "even passes", "radix 8"],
)
def test_the_radix_sort_equals_a_stable_argsort_of_the_codes(renderer, knobs):
    """Many triangles share a code (copies of a few triangles, in scrambled order): the sort is
    stable exactly when equal codes keep the triangles' order."""
    rng = np.random.default_rng(11)
    positions = rng.uniform(-1, 1, (300, 3))
    faces = rng.integers(0, 300, (100, 3))[rng.integers(0, 100, 5000)]
    tracer = RayTracer(renderer.device, RenderSettings(**knobs))
    tracer.build(positions, faces)
    keys, values = sorted_build(tracer)
    codes = np.empty(len(faces), np.int64)
    codes[values] = keys  # the device's code of each triangle
    assert len(np.unique(codes)) < len(faces) // 10
    np.testing.assert_array_equal(values, np.argsort(codes, kind="stable"))
    np.testing.assert_array_equal(codes, morton_codes(positions, faces))


def test_every_box_bounds_its_children_and_its_triangles(built):
    tracer, positions, faces = built
    n = tracer.num_leaves
    lo = tracer.read("bvh_lo", np.float32, (2 * n, 4))[:, :3]
    hi = tracer.read("bvh_hi", np.float32, (2 * n, 4))[:, :3]
    ids = tracer.read("bvh_tri_id", np.int32, tracer.num_keys).reshape(n, -1)
    live = -(-len(faces) // tracer.settings.bvh_leaf)
    for leaf in range(n):
        tri = ids[leaf][ids[leaf] >= 0] if leaf < live else []
        if len(tri):
            pts = positions[faces[tri]].reshape(-1, 3)
            np.testing.assert_allclose(lo[n + leaf], pts.min(0), rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(hi[n + leaf], pts.max(0), rtol=1e-6, atol=1e-6)
        else:
            assert np.all(lo[n + leaf] > hi[n + leaf])
    inner = np.arange(1, n)
    np.testing.assert_array_equal(lo[inner], np.minimum(lo[2 * inner], lo[2 * inner + 1]))
    np.testing.assert_array_equal(hi[inner], np.maximum(hi[2 * inner], hi[2 * inner + 1]))


@pytest.mark.parametrize("wg_bvh, num_tris", [(4, 5), (4, 1000), (16, 3), (64, 2000), (64, 20000)])
def test_the_inner_boxes_equal_numpys_unions_whatever_the_launches(renderer, wg_bvh, num_tris):
    """bvh_levels joins a level and, per work-group, the levels above it: the tree of every
    size and group width (one partial group, several launches) equals NumPy's bottom-up union
    of the leaf boxes, and its launches are as few as each group's subtree allows."""
    rng = np.random.default_rng(num_tris)
    corners = rng.uniform(-3, 3, (num_tris, 1, 3)) + rng.normal(0, 0.2, (num_tris, 3, 3))
    tracer = RayTracer(renderer.device, RenderSettings(wg_bvh=wg_bvh, radix_run=4))
    tracer.build(corners.reshape(-1, 3), np.arange(3 * num_tris).reshape(-1, 3))
    n = tracer.num_leaves
    lo = tracer.read("bvh_lo", np.float32, (2 * n, 4))
    hi = tracer.read("bvh_hi", np.float32, (2 * n, 4))
    expect_lo, expect_hi = lo.copy(), hi.copy()
    for node in range(n - 1, 0, -1):
        expect_lo[node] = np.minimum(expect_lo[2 * node], expect_lo[2 * node + 1])
        expect_hi[node] = np.maximum(expect_hi[2 * node], expect_hi[2 * node + 1])
    np.testing.assert_array_equal(lo[1:n, :3], expect_lo[1:n, :3])
    np.testing.assert_array_equal(hi[1:n, :3], expect_hi[1:n, :3])
    # The tree has log2(n) levels above the leaves; a launch joins log2(wg_bvh) + 1 of them.
    levels = n.bit_length() - 1
    launches = [name for name, _ in tracer.build_events if name == "bvh_levels"]
    assert len(launches) == -(-levels // (wg_bvh.bit_length()))


def test_nearest_hits_equal_embree_away_from_edges(built):
    tracer, positions, faces = built
    origins, dirs = random_rays(20000)
    tri, bary, t = tracer.trace(origins, dirs)
    mesh = trimesh.Trimesh(positions, faces, process=False)
    ref = np.asarray(ray_pyembree.RayMeshIntersector(mesh).intersects_first(origins, dirs))
    assert 0.3 < np.mean(ref >= 0) < 0.9  # both hits and misses are tested
    # Away from edges: the reference hit is more than 1e-4 inside its triangle, and no other
    # hit of either tracer is within a relative 1e-5 of its distance.
    hit = ref >= 0
    t_ref, b_ref = np.full(len(ref), np.inf), np.zeros((len(ref), 3))
    t_ref[hit], b_ref[hit] = exact_hit(positions, faces, ref[hit], origins[hit], dirs[hit])
    mine = tri >= 0
    t_mine = np.full(len(tri), np.inf)
    t_mine[mine], _ = exact_hit(positions, faces, tri[mine], origins[mine], dirs[mine])
    clear = ~hit | (b_ref.min(1) > 1e-4)
    with np.errstate(invalid="ignore"):  # inf - inf where both miss
        tie = np.abs(t_mine - t_ref) <= 1e-5 * np.maximum(t_ref, 1)
    clear &= ~(mine & hit & (tri != ref) & tie)
    assert clear.mean() > 0.98
    np.testing.assert_array_equal(tri[clear], ref[clear])
    # The hit's distance and barycentrics are float32 versions of the exact ones.
    both = clear & hit
    np.testing.assert_allclose(t[both], t_ref[both], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(bary[both], b_ref[both, 1:], atol=1e-4)


def test_a_ray_through_a_shared_edge_or_vertex_hits_a_triangle(renderer):
    """Watertightness: a fan of triangles around the origin in the z = 0 plane, rays straight
    down through its shared edges and its centre vertex."""
    angles = np.linspace(0, 2 * np.pi, 9)[:-1]
    ring = np.c_[np.cos(angles), np.sin(angles), np.zeros(8)] * 2.0
    positions = np.vstack([[0, 0, 0], ring])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % 8] for i in range(8)])
    tracer = RayTracer(renderer.device, RenderSettings(wg_bvh=16, radix_run=4))
    tracer.build(positions, faces)
    radii = np.linspace(0.0, 1.8, 50)
    origins = np.concatenate([np.c_[np.cos(a) * radii, np.sin(a) * radii, np.full(50, 3.0)] for a in angles])
    tri, _, t = tracer.trace(origins, np.tile([0.0, 0.0, -1.0], (len(origins), 1)))
    assert np.all(tri >= 0)
    np.testing.assert_allclose(t, 3.0, rtol=1e-6)


def test_culled_back_faces_are_passed_through(renderer):
    """Two parallel quads facing +z, the nearer culled: a ray from above hits its front, a ray
    from below passes its back and hits the other quad's back only where that is two-sided."""
    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    positions = np.vstack([quad, quad + (0, 0, 1)])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    tracer = RayTracer(renderer.device, RenderSettings(wg_bvh=16, radix_run=4))
    tracer.build(positions, faces, cull_back=[False, False, True, True])
    origins = np.array([[0.2, 0.3, 3.0], [0.2, 0.3, -3.0], [0.2, 0.3, 0.5]])
    dirs = np.array([[0, 0, -1.0], [0, 0, 1.0], [0, 0, 1.0]])
    tri, _, t = tracer.trace(origins, dirs)
    assert tri[0] in (2, 3) and t[0] == pytest.approx(2.0)
    assert tri[1] in (0, 1) and t[1] == pytest.approx(3.0)
    assert tri[2] == -1
