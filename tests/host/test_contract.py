"""The host/device contract: sizes at the 2^31 boundary fail cleanly, never wrap."""

import numpy as np
import pytest
import trimesh

from clreflect import Camera, Material, Object, Reflection, RenderSettings, Renderer, Scene
from clreflect.host import contract
from clreflect.host.device import DeviceError
from clreflect.host.pipeline import Pipeline
from tests.conftest import mesh_from_trimesh


def test_counts_up_to_the_limit_pass_and_past_it_fail():
    assert contract.check_count("tile_tris", contract.INDEX_LIMIT, 4) == contract.INDEX_LIMIT
    # 2^31 entries wrapped the old signed pool counter negative; 2^31 - 1 is INT_MAX itself,
    # past which the kernels' look-ahead indices (r + 3, a chunk's end) would wrap.
    for count in (contract.INDEX_LIMIT + 1, 2 ** 31 - 1, 2 ** 31, 2 ** 32 + 5, -1):
        with pytest.raises(contract.SizeLimitError, match=f"'tile_tris' needs {count} elements"):
            contract.check_count("tile_tris", count, 4)
    assert contract.INDEX_LIMIT + 2 ** 16 == 2 ** 31


def test_grown_capacity_stays_within_the_limit():
    assert contract.grown_capacity(1000, 1.25, 1024) == 2274
    near = contract.INDEX_LIMIT - 10
    assert contract.grown_capacity(near, 1.25, 1024) == contract.INDEX_LIMIT
    assert contract.grown_capacity(100, 1.25, 64, limit=120) == 120


def test_a_pool_need_past_2_31_is_a_clean_error_not_a_launch():
    """The 4100-triangle, 8192 x 8192 case needed more than 2^31 entries: the host refuses
    to size a pool the kernels' int indices cannot address."""
    pipeline = Pipeline(settings=RenderSettings())
    with pytest.raises(DeviceError, match=r"out of device memory: buffer 'tile_tris' needs 2147483648 elements "
                                          r"\(8589934592 bytes\)"):
        pipeline._grow(0, 2 ** 31)
    assert pipeline.pool_capacity == RenderSettings().initial_pool
    assert pipeline._grow(0, contract.INDEX_LIMIT - 5)
    assert pipeline.pool_capacity == contract.INDEX_LIMIT


def test_scene_tables_past_the_limit_fail_before_any_upload():
    """22 reflectors with 4096-texel cube faces: 2.2 G cube texels, past int indices."""
    ball = mesh_from_trimesh(trimesh.creation.icosphere(1), "ball")
    objs = tuple(Object(ball, Material(reflectivity=0.5), position=(3.0 * k, 0, -5),
                        reflection=Reflection(method="box", cube_size=4096)) for k in range(22))
    scene = Scene(Camera((0, 0, 3), (0, 0, -1), width=32, height=24), objs)
    renderer = Renderer()
    with pytest.raises(DeviceError, match="out of device memory: buffer 'cube_texels' needs 2214592512 elements"):
        renderer.render(scene)
    assert renderer.pipeline.buffers == {}


def test_setup_counter_bound_is_checked():
    """counters[0] may reach 5 pieces per triangle and view: checked like a buffer."""
    with pytest.raises(contract.SizeLimitError, match="'counters' needs"):
        contract.check_count("counters", contract.MAX_APPENDED_PER_TRIANGLE * (2 ** 29), 4)
    assert np.int64(contract.MAX_APPENDED_PER_TRIANGLE) * (2 ** 28) < contract.INDEX_LIMIT
