"""The same work on a 2-worker Dask LocalCluster (1 thread each, as CI's 2 cores allow) and
in one process: a 12-frame animation image for image, a sweep row for row (times aside),
stability points, tune settings and calibration candidates; a worker killed mid-run costs a
retry, never a frame; each worker gets its share of the cores for PoCL."""

import dataclasses
import os
import signal

import numpy as np
import pytest

pytest.importorskip("distributed")

from clreflect import Renderer, RenderSettings, animate  # noqa: E402
from clreflect.distributed import POCL_THREAD_VARS, Engine, available_cores, in_process  # noqa: E402
from clreflect.scene.animation import Animation, Key, Keyframes, Orbit  # noqa: E402

from .test_animate import room  # noqa: E402

FRAMES = 12
SETTINGS = RenderSettings(reuse_cube_maps=True)
ANIMATION = Animation(
    frames=FRAMES,
    fps=12,
    camera=Orbit(target=(0, 0.5, 0), radius=3, height=0.8),
    objects={
        "crate": Keyframes(
            (Key(0, rotation=(0, 0, 0)), Key(5, rotation=(0, 0, 0)), Key(FRAMES - 1, rotation=(0, 120, 0)))
        )
    },
)


@pytest.fixture(scope="module")
def cluster():
    with Engine(workers=2, settings=SETTINGS) as engine:
        yield engine


@pytest.fixture(scope="module")
def serial():
    return Renderer(settings=SETTINGS)


@pytest.fixture(scope="module")
def serial_frames(serial):
    return list(animate(room(ANIMATION), renderer=serial))


def test_workers_split_the_cores_for_pocl(cluster):
    assert cluster.workers == 2 and not cluster.is_local
    values = cluster.client.run(lambda: [os.environ.get(name) for name in POCL_THREAD_VARS])
    assert len(values) == 2
    share = str(max(1, available_cores() // 2))
    assert all(v == [share, share] for v in values.values())


def test_animation_equals_the_serial_run(cluster, serial_frames):
    frames = list(animate(room(ANIMATION), engine=cluster))
    assert len(frames) == FRAMES
    for f, (a, b) in enumerate(zip(frames, serial_frames, strict=True)):
        np.testing.assert_array_equal(a.rgb, b.rgb, err_msg=f"frame {f}")
        np.testing.assert_array_equal(a.srgb, b.srgb, err_msg=f"frame {f}")
    # Frames 1-5 move only the camera: some worker kept its cube faces for at least one.
    assert any(frame.stats["cube_maps_reused"] for frame in frames[1:6])


TIMES = ("ms", "front_ms", "gap")


def test_sweep_equals_the_serial_run_row_for_row(cluster, serial):
    from clreflect.bench.sweep import sweep_scene

    axes = dict(
        methods=("box", "depth"),
        cube_sizes=(16, 32),
        resolutions=((40, 30),),
        segments=(12, 24),
        max_error=0.5,
        min_time=0.0,
    )
    here = sweep_scene("mirror_sphere", serial, **axes)
    there = sweep_scene("mirror_sphere", engine=cluster, **axes)
    assert len(here) == len(there) == 2 * 2 * 2 + 1

    def untimed(row):
        return {k: v for k, v in row.items() if k not in TIMES and k != "pareto"}

    # The auto row's choice among finalists is by measured time, so only the grid is compared.
    assert [untimed(r) for r in here[:-1]] == [untimed(r) for r in there[:-1]]
    assert there[-1]["auto"] and there[-1]["meets_budget"] == (there[-1]["mae"] <= 0.5)


def test_stability_points_equal_the_serial_run(cluster, serial):
    from clreflect.studies import stability

    sweeps = (
        dataclasses.replace(stability.REFLECTION_SWEEPS[0], values=(1.0, 0.1)),
        dataclasses.replace(stability.RASTER_SWEEPS[0], values=(5.0, 500.0)),
    )
    here = stability.run(serial, width=40, height=30, sweeps=sweeps)
    there = stability.run(width=40, height=30, sweeps=sweeps, engine=cluster)
    assert len(here) == 2 * len(stability.REFLECTION_METHODS) + 2
    assert repr(here) == repr(there)  # NaN errors compare equal as text


def test_tune_settings_measured_on_the_workers(cluster, serial):
    from clreflect.fpga import tune

    grid = {"tile_log2": (3, 4), "shade_lanes": (8, 16)}
    scene = dataclasses.replace(room(None), camera=dataclasses.replace(room(None).camera, width=48, height=32))
    key, candidates = tune.measure_on(cluster, scene, grid, frames=1, warmup=0)
    assert key == tune.device_key(serial.device)
    from clreflect.host.fitted import fitted_settings

    assert candidates[0].is_default and candidates[0].settings == fitted_settings(serial.device.profile)
    assert [c.knobs for c in candidates[1:]] == [k for k, _ in tune.grid_settings(grid)]
    assert all(c.settings == dataclasses.replace(candidates[0].settings, **c.knobs) for c in candidates)
    assert all(c.median_ms > 0 for c in candidates)


def test_calibration_candidates_measured_on_the_workers(cluster, serial):
    from clreflect.reference.accuracy import mirror_error
    from clreflect.reference.quality import calibrate, with_choices
    from clreflect.reference.truth import render_truth

    scene = room(None)
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=64, height=48))
    truth = render_truth(scene)
    resolved, choices = calibrate(scene, 0.2, None, truth=truth, engine=cluster, frames=1)
    (choice,) = choices
    assert choice.meets_budget and choice.measured_ms > 0
    # The error the workers measured is the error of that set-up rendered here.
    here = mirror_error(serial.render(with_choices(scene, choices)).rgb, truth)["mae"]
    assert choice.measured_error == here <= 0.2


def test_in_process_engine_runs_the_same_tasks(serial):
    engine = in_process(serial)
    assert engine.is_local and engine.describe() == "in-process (1 worker)"
    assert engine.map(lambda renderer, shared, item: (renderer is serial, shared, item), [1, 2], shared="s") == [
        (True, "s", 1),
        (True, "s", 2),
    ]


def test_a_worker_killed_mid_run_costs_no_frame(cluster, serial_frames):
    """After the tests of the `cluster` fixture: the killed worker's nanny starts a new one."""
    pids = list(cluster.client.run(os.getpid).values())
    results = {}
    from clreflect.animate import _frame_task

    for i, image in cluster.map_unordered(_frame_task, list(range(FRAMES)), shared=room(ANIMATION)):
        results[i] = image
        if len(results) == 1:
            os.kill(pids[0], signal.SIGKILL)
    assert sorted(results) == list(range(FRAMES))
    assert pids[0] not in cluster.client.run(os.getpid).values()
    for f in range(FRAMES):
        np.testing.assert_array_equal(results[f].rgb, serial_frames[f].rgb, err_msg=f"frame {f}")


def test_a_running_cluster_through_its_scheduler(serial_frames):
    """Workers started without clreflect's environment get their PoCL share from the plugin.
    Last in this module: its own cluster's event loop stays out of the others' way."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0", silence_logs=50) as running:
        with Engine(scheduler=running.scheduler_address, settings=SETTINGS) as engine:
            assert engine.workers == 2 and engine.describe().startswith("2 Dask workers at tcp://")
            values = engine.client.run(lambda: os.environ.get(POCL_THREAD_VARS[0]))
            assert set(values.values()) == {str(max(1, available_cores() // 2))}
            frames = list(animate(room(ANIMATION), frames=[0, 7], engine=engine))
    np.testing.assert_array_equal(frames[0].rgb, serial_frames[0].rgb)
    np.testing.assert_array_equal(frames[1].rgb, serial_frames[7].rgb)
