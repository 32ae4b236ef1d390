"""quality = "auto": the choice follows the budget and the scene, and rewrites the scene."""

import pytest

from clreflect.reference.quality import (
    CUBE_SIZES,
    METHODS,
    apply_auto_quality,
    choose,
    off_proxy_fraction,
    predict_error,
    sphere_radius,
    sphere_segments,
)
from clreflect.scene import primitives
from clreflect.scene.model import SceneError
from clreflect.scene.probes import plan_probes
from clreflect.scenes import mirror as mirror_scenes


def test01_sphere_detection():
    assert sphere_radius(primitives.sphere(0.75, 24, 12)) == pytest.approx(0.75)
    assert sphere_radius(primitives.box(1.6)) is None  # corners equidistant, normals not radial
    assert sphere_radius(primitives.plane((2.0, 2.0))) is None


def test02_tighter_budget_costs_more():
    scene = mirror_scenes.mirror_sphere(128, "box", width=160, height=120)
    loose, tight = choose(scene, 0.2)[0], choose(scene, 0.02)[0]
    assert loose.meets_budget and tight.meets_budget
    assert loose.predicted_cost <= tight.predicted_cost
    assert tight.predicted_error <= 0.02 and loose.method in METHODS and tight.cube_size in CUBE_SIZES


def test03_unreachable_budget_takes_the_most_accurate():
    scene = mirror_scenes.mirror_cube(128, "box", width=160, height=120)
    choice = choose(scene, 1e-6)[0]
    assert not choice.meets_budget
    best = min(predict_error(m, s, choice.screen, choice.off_proxy) for m in METHODS for s in CUBE_SIZES)
    assert choice.predicted_error == pytest.approx(best)


def test04_apply_rewrites_the_reflector():
    scene = mirror_scenes.mirror_sphere(128, "box", width=160, height=120)
    auto, (choice,) = apply_auto_quality(scene, 0.05)
    obj = auto.objects[choice.object_index]
    assert (obj.reflection.method, obj.reflection.cube_size) == (choice.method, choice.cube_size)
    assert obj.mesh.num_tris == choice.segments * choice.segments - 2 * choice.segments
    assert all(a is b for i, (a, b) in enumerate(zip(auto.objects, scene.objects)) if i != choice.object_index)


def test05_scene_features():
    scene = mirror_scenes.empty_box_room_cube(64, "box", width=64, height=48)
    probe = plan_probes(scene)[0]
    # An empty room: everything the mirror sees lies on the box proxy.
    assert off_proxy_fraction(scene, probe.object_index, probe.center, probe.box_min, probe.box_max) == 0.0
    crowded = mirror_scenes.mirror_cube(64, "box", width=64, height=48)
    probe = plan_probes(crowded)[0]
    assert off_proxy_fraction(crowded, probe.object_index, probe.center, probe.box_min, probe.box_max) > 0.0
    # Finer silhouettes for bigger spheres on screen; the scene's own mesh is the finest level.
    assert min(sphere_segments(400.0, 384)) > min(sphere_segments(40.0, 384))
    assert max(sphere_segments(40.0, 96)) == 96


def test06_bad_budget():
    scene = mirror_scenes.mirror_sphere(64, "box", width=32, height=24)
    with pytest.raises(SceneError, match="max_error"):
        choose(scene, 0.0)
    with pytest.raises(SceneError, match="expected a Scene"):
        apply_auto_quality("scene", 0.1)


def test07_calibrated_auto_meets_the_budget(renderer):
    """Through the Renderer: quality = "auto" measures candidates against the truth once."""
    import dataclasses

    from clreflect.reference.accuracy import mirror_error
    from clreflect.reference.truth import render_truth

    fixed = mirror_scenes.flat_mirror(64, "classic", 96, 72)
    scene = dataclasses.replace(fixed, quality="auto", max_error=0.05)
    image = renderer.render(scene)
    (choice,) = image.stats["auto"]
    assert choice["meets_budget"] and choice["measured_error"] <= 0.05 and choice["measured_ms"] > 0
    assert choice["method"] in ("box", "depth", "hybrid", "traced")  # classic and paper cannot correct a flat mirror
    # The image is the calibrated set-up's, and its error is what calibration measured.
    assert abs(mirror_error(image.rgb, render_truth(fixed))["mae"] - choice["measured_error"]) < 1e-6
    # Calibrated once per scene object: the second frame reuses the choice.
    assert renderer.render(scene).stats["auto"] == image.stats["auto"]


SCENE_TOML = """
quality = "{quality}"
max_error = 0.02
[camera]
position = [0, 0, 4]
target = [0, 0, 0]
[[objects]]
primitive = "sphere"
reflectivity = 0.5
"""


def test08_quality_in_scene_files(tmp_path):
    from clreflect.io.scenefile import load_scene

    path = tmp_path / "auto.toml"
    path.write_text(SCENE_TOML.format(quality="auto"))
    scene = load_scene(path)
    assert (scene.quality, scene.max_error) == ("auto", 0.02)
    path.write_text(SCENE_TOML.format(quality="best"))
    with pytest.raises(SceneError, match="auto.toml.*quality.*'best'"):
        load_scene(path)


def test09_antialiased_auto_is_graded_against_the_box_filtered_truth(renderer, monkeypatch):
    """A scene with samples > 1 has its candidates measured against the box-filtered truth
    (quality.truth_samples), its samples and filters chosen too (quality.chooses_image), and
    renders what was chosen."""
    import dataclasses

    from clreflect.reference import quality
    from clreflect.reference.accuracy import image_error
    from clreflect.reference.truth import render_truth

    # Two image candidates, not all 18: each is a program build of its own, and what is checked
    # here is the path from the scene to the rendered choice (test10 checks the choice itself).
    every = quality.image_candidates
    monkeypatch.setattr(
        quality,
        "image_candidates",
        lambda: every(samples=(1, 4), texture_filters=("bilinear",), cube_filters=("bilinear",)),
    )

    fixed = dataclasses.replace(mirror_scenes.flat_mirror(64, "classic", 64, 48), samples=4)
    assert quality.truth_samples(fixed) == quality.BOX_SAMPLES and quality.chooses_image(fixed)
    assert quality.truth_samples(dataclasses.replace(fixed, samples=None)) == 1
    assert not quality.chooses_image(dataclasses.replace(fixed, samples=None))
    scene = dataclasses.replace(fixed, quality="auto", max_error=0.08)
    image = renderer.render(scene)
    (choice,) = image.stats["auto"]
    settings = renderer.pipeline.settings
    assert (settings.samples, settings.texture_filter, settings.cube_filter) == (
        choice["samples"],
        choice["texture_filter"],
        choice["cube_filter"],
    )
    errors = image_error(image.rgb, render_truth(fixed, samples=quality.BOX_SAMPLES))
    assert abs(errors["mirror"]["mae"] - choice["measured_error"]) < 1e-6
    assert abs(errors["edges"]["mae"] - choice["measured_edge_error"]) < 1e-6
    assert choice["measured_error"] <= 0.08 and choice["measured_edge_error"] <= 0.08
    assert f"{choice['samples']} samples per pixel" in "\n".join(image.notes())


def test10_auto_chooses_the_samples_the_budget_needs(renderer):
    """Between one and four samples per pixel, auto takes one where its edges meet the budget
    and four where only four do: against the box-filtered truth, measured here first."""
    import dataclasses

    from clreflect.reference import quality
    from clreflect.reference.truth import render_truth

    fixed = dataclasses.replace(mirror_scenes.flat_mirror(64, "box", 64, 48), samples=4)
    truth = render_truth(fixed, samples=quality.BOX_SAMPLES)
    edges = {
        n: quality.image_error_of(renderer.render(dataclasses.replace(fixed, samples=n)).rgb, truth)[1] for n in (1, 4)
    }
    assert edges[4] < 0.7 * edges[1]
    candidates = quality.image_candidates(samples=(1, 4), texture_filters=("bilinear",), cube_filters=("bilinear",))
    assert [c[1] for c in candidates] == [1, 4]  # one sample is predicted cheaper
    # Both budgets leave room for the mirror's own error (0.04-0.06 here). reach 1: no timed
    # finalists beyond the first fit (four samples are predicted 1.5 x one's cost), so that a
    # frame timed on a loaded machine cannot pick four where one meets the budget (test11
    # checks how finalists are timed).
    for budget, want in ((0.5 * (edges[1] + edges[4]), 4), (1.2 * edges[1], 1)):
        _, (choice,) = quality.calibrate(fixed, budget, renderer, truth=truth, image=candidates, frames=1, reach=1.0)
        assert choice.meets_budget and choice.samples == want, (budget, edges, choice)
        assert choice.measured_edge_error <= budget and choice.measured_error <= budget


def test11_finalists_are_timed_round_robin(renderer):
    """calibrate times its finalists frame by frame in turn (after a warm-up frame each), not
    one after another, so that a load change during calibration cannot favour the last."""
    import dataclasses

    from clreflect.reference import quality

    order = []

    class Recording:
        def render(self, scene):
            order.append(scene.camera.width)
            return renderer.render(scene)

    base = mirror_scenes.flat_mirror(32, "classic", 40, 30)
    scenes = [dataclasses.replace(base, camera=dataclasses.replace(base.camera, width=w)) for w in (40, 48, 56)]
    times = quality._side_by_side_ms(Recording(), 3, scenes)
    assert order == [40, 48, 56] * 4
    assert len(times) == 3 and all(ms > 0 for ms in times)
