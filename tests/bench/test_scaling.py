"""The scaling run: an orbit that starts at the scene's own camera, and one row per worker
count with the core split (no timing assertions)."""

import dataclasses

import numpy as np
import pytest

from clreflect.bench.scaling import cpu_description, format_rows, measure, orbit_of
from clreflect.distributed import available_cores
from clreflect.scene.animation import scene_at

from ..test_animate import room


def test_orbit_starts_at_the_scene_camera_and_keeps_its_distance():
    scene = orbit_of(room(None), 8)
    cam = scene.camera
    np.testing.assert_allclose(scene_at(scene, scene.animation, 0).camera.position, cam.position, atol=1e-12)
    for f in range(8):
        eye = np.subtract(scene_at(scene, scene.animation, f).camera.position, cam.target)
        assert np.hypot(eye[0], eye[2]) == pytest.approx(np.hypot(*np.subtract(cam.position, cam.target)[[0, 2]]))


def test_rows_per_worker_count():
    pytest.importorskip("distributed")
    scene = orbit_of(dataclasses.replace(room(None), name="tiny"), 2)
    rows = measure(scene, (1, 2), rounds=1)
    assert [r["workers"] for r in rows] == [1, 2]
    assert rows[1]["pocl_threads"] == max(1, available_cores() // 2)
    assert all(r["frames"] == 2 and r["fps"] > 0 for r in rows)
    text = format_rows(rows, scene, cpu_description())
    assert text.startswith("tiny: 2 frames of 32x24") and len(text.splitlines()) == 4
