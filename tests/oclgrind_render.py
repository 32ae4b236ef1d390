"""Renders tiny scenes and saves their linear RGB as .npz (driven by tests/test_oclgrind.py).

    python tests/oclgrind_render.py OUT.npz [--device NAME] [--case NAME ...]

Run it under oclgrind with `--device Oclgrind`, e.g.

    PYOPENCL_NO_CACHE=1 oclgrind --check-api --data-races --uninitialized \
        --build-options -cl-opt-disable python tests/oclgrind_render.py out.npz --device Oclgrind

and plainly (default device: PoCL) for the reference. Every case is an icosphere
(subdivision 1) in front of a plane at a few dozen pixels; together they reach every
kernel and every branch of the shade stage (textures, environment, all five reflection
methods, both tile sizes, partial tiles, near-plane clipping in the cube-face views).
Each case is saved as an (H, W, 3) float32 array under its name.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np
import trimesh

import clreflect
from clreflect.host.device import Device
from clreflect.scene.model import Camera, Environment, Light, Material, Mesh, Object, Reflection, Scene, Texture
from clreflect.settings import RenderSettings


def to_mesh(tm: trimesh.Trimesh, name: str) -> Mesh:
    positions = np.asarray(tm.vertices, np.float32)
    normals = np.asarray(tm.vertex_normals, np.float32)
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    uvs = (positions[:, :2] - lo[:2]) / np.maximum(hi[:2] - lo[:2], 1e-6) * 2.0  # wraps once
    return Mesh(
        positions=positions,
        normals=normals,
        uvs=uvs.astype(np.float32),
        faces=np.asarray(tm.faces, np.int32),
        name=name,
    )


def checker(n: int = 4) -> np.ndarray:
    i, j = np.indices((n, n))
    on = ((i + j) % 2).astype(np.float32)[..., None]
    return on * np.array([0.9, 0.9, 0.2], np.float32) + (1.0 - on) * np.array([0.1, 0.3, 0.8], np.float32)


def environment(size: int = 4) -> Environment:
    faces = np.empty((6, size, size, 3), np.float32)
    for k in range(6):
        faces[k] = np.linspace(0.1, 0.9, size, dtype=np.float32)[:, None, None] * (0.3 + 0.1 * k)
    return Environment(faces=faces)


def tiny_scene(width=32, height=24, method=None, textured=False, env=False, blinn=False, two_sided=False) -> Scene:
    """An icosphere (subdivision 1) in front of a plane; reflective when `method` is given."""
    sphere = to_mesh(trimesh.creation.icosphere(subdivisions=1, radius=1.0), "icosphere")
    plane = to_mesh(trimesh.creation.box(extents=(6.0, 4.0, 0.1)), "plane")
    sphere_material = Material(
        color=(0.8, 0.3, 0.2),
        specular=(0.5, 0.5, 0.5),
        shininess=24.0,
        specular_model="blinn" if blinn else "phong",
        reflectivity=0.5 if method else 0.0,
    )
    plane_material = Material(
        color=(0.3, 0.6, 0.9),
        cull="none" if two_sided else "back",
        color_texture=Texture(checker(), filter="nearest" if blinn else "bilinear", wrap="clamp" if blinn else "repeat")
        if textured
        else None,
    )
    objects = (
        Object(
            sphere,
            material=sphere_material,
            position=(0.2, 0.0, 0.0),
            reflection=Reflection(method=method or "box", cube_size=8),
            name="sphere",
        ),
        Object(plane, material=plane_material, position=(0.0, 0.0, -2.0), rotation=(0.0, 10.0, 0.0), name="plane"),
    )
    camera = Camera(
        position=(0.0, 0.5, 4.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_y=50.0, width=width, height=height
    )
    lights = (
        Light(position=(3.0, 4.0, 5.0), color=(1.0, 1.0, 1.0)),
        Light(position=(-4.0, 1.0, 2.0), color=(0.3, 0.3, 0.5)),
    )
    return Scene(
        camera=camera,
        objects=objects,
        lights=lights,
        ambient=(0.1, 0.1, 0.1),
        environment=environment() if env else None,
    )


# Cases share settings where what they reach does not need its own (each distinct settings is a
# program build of its own, under Oclgrind and on PoCL, the suite's cost): 8-pixel tiles,
# several bins and setup's lane path for the depth march, the classic method and the overflow;
# one BVH build's knobs for traced and hybrid.
SMALL_TILES = RenderSettings(
    tile_log2=3, bin_tiles_log2=1, cube_filter="nearest", march_steps=8, setup_lanes=4, wg_setup=16
)
BVH_KNOBS = RenderSettings(march_steps=8, wg_bvh=4, radix_run=2, radix_bits=4)

CASES = {
    # the plain case: no cube maps, tile 16 (two by two tiles), one bin
    "plain": (dict(), RenderSettings()),
    # box-corrected reflections, textured plane, environment map, partial 16-pixel tiles
    "box": (dict(width=30, height=20, method="box", textured=True, env=True), RenderSettings()),
    # distance-marched reflections, nearest cube filter, 8-pixel tiles, several bins, Blinn, clamp;
    # setup's lane path (4 triangles per work-item)
    "depth": (
        dict(method="depth", textured=True, blinn=True, two_sided=True),
        SMALL_TILES,
    ),
    "sphere": (dict(width=24, height=16, method="sphere", env=True), RenderSettings()),
    # 4 samples per pixel (the samples stage: per-sample raster, the resolve's extra shading)
    "msaa": (dict(width=30, height=20, method="box", textured=True, env=True), RenderSettings(samples=4)),
    # box reflections filtered in the cube maps' mip chains (the mip stage, the ray cones), the
    # textures in theirs (the uv footprints, the levels' lookups, the anisotropic taps)
    "trilinear": (
        dict(width=30, height=20, method="box", textured=True, env=True),
        RenderSettings(cube_filter="trilinear", texture_filter="anisotropic"),
    ),
    "classic": (dict(width=24, height=16, method="classic"), SMALL_TILES),
    "paper": (dict(width=24, height=16, method="paper", env=True), RenderSettings()),
    # traced reflections (two bounces), textured, environment map; radix groups of 8 keys so that
    # the BVH build's sort spans several groups and a partial last one, 4-bit digits
    "traced": (dict(method="traced", textured=True, env=True), BVH_KNOBS),
    # the depth march, and traced rays where its cube map cannot answer (one bounce)
    "hybrid": (
        dict(method="hybrid", textured=True, two_sided=True),
        dataclasses.replace(BVH_KNOBS, max_bounces=1),
    ),
    # "depth" again with a tile-list pool and a clipped-piece capacity too small: the first
    # pass overflows both (bins that do not fit write nothing), the retry must match "depth"
    "overflow": (
        dict(method="depth", textured=True, blinn=True, two_sided=True),
        dataclasses.replace(SMALL_TILES, initial_pool=16, initial_extra=1),
    ),
}


def keep_released_buffers() -> list:
    """Makes `cl.Buffer.release` keep the buffer alive until exit; returns the kept buffers.

    Oclgrind 21.10's --uninitialized check reports every read of a buffer created after
    another was released (and filled by a kernel before the read) as uninitialized: with
    pyopencl, fill a 16-int buffer, release it, create and fill a 64-int one, read it in a
    kernel: 96 reports; the same without the release: none. The pipeline releases a buffer it
    outgrows (the "overflow" case's retry), so under Oclgrind nothing is released.
    """
    import pyopencl as cl

    kept = []
    cl.Buffer.release = lambda self: kept.append(self)
    return kept


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="output .npz: one (H, W, 3) float32 linear RGB array per case")
    parser.add_argument("--device", default=None, help="device name substring (default: PoCL)")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="case(s) to render (default: all)")
    args = parser.parse_args(argv)
    if args.device == "Oclgrind":
        keep_released_buffers()
    # One device for every case: it caches the programs per build options, so that cases whose
    # settings compile alike (plain, box, sphere, paper; depth and overflow) build once. Each
    # case renders with a renderer of its own, kept to the end: a finished case's buffers freed
    # in the shared context would trip the --uninitialized check as releases do (above).
    device = Device(args.device)
    renderers, images = [], {}
    for name in args.case or list(CASES):
        scene_args, settings = CASES[name]
        renderers.append(clreflect.Renderer(device, settings))
        image = renderers[-1].render(tiny_scene(**scene_args))
        images[name] = np.asarray(image.rgb, np.float32)
        images[f"{name}.retries"] = np.int64(image.stats["retries"])
        print(f"{name}: {images[name].shape} mean {images[name].mean():.4f} stats {image.stats}", flush=True)
    np.savez(args.out, **images)
    return 0


if __name__ == "__main__":
    sys.exit(main())
