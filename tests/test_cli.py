"""The command line: same results as the API, clear errors, nothing written on failure."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image as PILImage

from clreflect import render
from clreflect.cli import main
from clreflect.io.scenefile import load_scene

SCENE = """
ambient = [0.1, 0.1, 0.1]
[camera]
position = [0, 0, 4]
target = [0, 0, 0]
fov_y = 50
width = 48
height = 36
[[lights]]
position = [2, 3, 4]
color = [1, 1, 1]
[[objects]]
primitive = "sphere"
radius = 1.0
color = [0.8, 0.2, 0.2]
specular = [0.5, 0.5, 0.5]
"""


def test01_cli_and_api_agree(tmp_path, capsys):
    path = tmp_path / "ball.toml"
    path.write_text(SCENE)
    assert main(["render", str(path), "-o", str(tmp_path / "ball.npy")]) == 0
    assert main(["render", str(path), "-o", str(tmp_path / "ball.png")]) == 0
    out = capsys.readouterr().out
    assert "raster" in out and "shade" in out
    api = render(load_scene(path))
    assert np.array_equal(np.load(tmp_path / "ball.npy"), api.rgb)
    assert np.array_equal(np.asarray(PILImage.open(tmp_path / "ball.png")), api.srgb)


@pytest.mark.parametrize(
    "text, message",
    [
        (SCENE.replace("fov_y = 50", "fov_y = 180"), "camera.fov_y"),
        (SCENE.replace("width = 48", "width = 0"), "camera.width"),
        (SCENE.replace("radius = 1.0", "radius = 1.0\nshiny = 3"), "shiny"),
        (SCENE.replace("color = [0.8, 0.2, 0.2]", "color = [0.8, nan, 0.2]"), "color"),
        (SCENE.replace("color = [0.8, 0.2, 0.2]", "color = [0.8, 0.2]"), "color"),
        (SCENE.replace('primitive = "sphere"\nradius = 1.0', 'mesh = "missing.obj"'), "missing.obj"),
    ],
)
def test02_bad_scene_names_the_problem_and_writes_nothing(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out.png"
    assert main(["render", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and message in err
    assert list(tmp_path.iterdir()) == [path]


def test03_bad_output_path_is_refused_before_rendering(tmp_path, capsys):
    assert main(["render", "-o", str(tmp_path / "out.tif")]) == 2
    assert "out.tif" in capsys.readouterr().err
    assert main(["render", "-o", str(tmp_path / "out.jpg"), "--bits", "16"]) == 2
    assert "out.jpg" in capsys.readouterr().err
    assert main(["render", "-o", str(tmp_path / "nowhere" / "out.png")]) == 2
    assert not any(tmp_path.iterdir())


def test04_default_scene_from_a_fresh_process(tmp_path):
    out = tmp_path / "default.png"
    done = subprocess.run(
        [sys.executable, "-m", "clreflect", "render", "-o", str(out)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert PILImage.open(out).size == (640, 480)
    for stage in ("vertex", "setup", "bin", "raster", "shade", "output"):
        assert stage in done.stdout


def _subcommands(parser, prefix=()):
    """(name path, parser) of every subcommand, nested ones (bench sweep) included."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield prefix + (name,), sub
                yield from _subcommands(sub, prefix + (name,))


def test05_version_and_a_description_for_every_command(capsys):
    from clreflect import __version__
    from clreflect.cli import build_parser

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"clreflect {__version__}"
    commands = dict(_subcommands(build_parser()))
    assert {
        ("render",),
        ("figure",),
        ("devices",),
        ("bench",),
        ("bench", "sweep"),
        ("bench", "stability"),
        ("tune",),
        ("export-kernels",),
        ("setup-icd",),
    } <= set(commands)
    for name, sub in commands.items():
        assert sub.description and len(sub.description) > 20, name
        options = {o for a in sub._actions for o in a.option_strings}
        assert {"-q", "-v"} <= options, name
        if name not in (("devices",), ("export-kernels",), ("setup-icd",)):
            assert "--device" in options, name


MIRROR = (
    'reflectivity = 0.5\nreflection = { method = "box", box_min = [-0.1, -0.1, -0.1], '
    "box_max = [0.1, 0.1, 0.1], cube_size = 16 }\n"
)


def test06_render_shows_fallbacks_writes_json_and_q_silences(tmp_path, capsys):
    path = tmp_path / "ball.toml"
    # A box proxy far inside the ball: reflection rays from its surface miss it.
    path.write_text(SCENE.replace("specular = [0.5, 0.5, 0.5]\n", "specular = [0.5, 0.5, 0.5]\n" + MIRROR))
    assert main(["render", str(path), "-o", str(tmp_path / "a.png"), "--json", str(tmp_path / "a.json")]) == 0
    out = capsys.readouterr().out
    report = json.loads((tmp_path / "a.json").read_text())
    assert report["stats"]["box_misses"] > 0 and "shade" in report["stage_times"]
    assert f"box_misses = {report['stats']['box_misses']}: " in out
    assert report["notes"] == [line for line in out.splitlines() if " = " in line and ": " in line]
    assert main(["render", str(path), "-o", str(tmp_path / "b.png"), "-q"]) == 0
    assert capsys.readouterr().out == ""
    assert np.array_equal(np.asarray(PILImage.open(tmp_path / "a.png")), np.asarray(PILImage.open(tmp_path / "b.png")))
    assert main(["render", str(path), "-o", str(tmp_path / "c.png"), "--json", str(tmp_path / "no" / "c.json")]) == 2
    assert not (tmp_path / "c.png").exists()


def test07_devices_marks_the_default_and_figure_takes_device(tmp_path, capsys):
    assert main(["devices"]) == 0
    lines = capsys.readouterr().out.splitlines()
    marked = [line for line in lines if line.startswith("* ")]
    assert len(marked) == 1 and marked[0].endswith("(default)") and len(lines) >= 1
    assert main(["figure", "6", "--device", "no such device", "-o", str(tmp_path / "f.png")]) == 3
    assert "no such device" in capsys.readouterr().err and not any(tmp_path.iterdir())


# As if an extra were not installed: importing its modules fails, find_spec finds nothing.
BLOCKED = """
import sys
for name in {names!r}:
    sys.modules[name] = None
from clreflect.cli import main
sys.exit(main({argv!r}))
"""


def _run_without(names, argv, cwd):
    code = BLOCKED.format(names=tuple(names), argv=list(argv))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=cwd)


@pytest.mark.parametrize(
    "names, argv, extra",
    [
        (("matplotlib",), ["bench", "sweep", "-o", "sweep_out"], "clreflect[bench]"),
        (("matplotlib",), ["bench", "stability", "-o", "s.png"], "clreflect[bench]"),
        (("OpenEXR",), ["render", "-o", "a.exr"], "clreflect[exr]"),
        (("scipy", "rtree"), ["figure", "7"], "clreflect[reference]"),
    ],
)
def test08_a_missing_extra_is_one_line_before_any_work(tmp_path, names, argv, extra):
    done = _run_without(names, argv, tmp_path)
    assert done.returncode == 3, done.stderr
    assert extra in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not any(tmp_path.iterdir())


def test09_peer_auto_skips_a_peer_that_cannot_run(tmp_path):
    path = tmp_path / "ball.toml"
    path.write_text(SCENE)
    argv = ["bench", "--scene", str(path), "--min-time", "0", "--no-roofline"]
    done = _run_without(("moderngl",), argv, tmp_path)
    assert done.returncode == 0, done.stderr
    assert "peer skipped" in done.stderr and "moderngl" in done.stderr and "shade" in done.stdout
    done = _run_without(("moderngl",), argv + ["--peer", "on"], tmp_path)
    assert done.returncode == 3 and "moderngl" in done.stderr and "shade" not in done.stdout


def test10_auto_quality_says_what_it_chose_and_what_it_replaced(tmp_path, capsys):
    path = tmp_path / "auto.toml"
    mirror = 'reflectivity = 0.8\nreflection = { method = "classic", cube_size = 32 }\n'
    path.write_text(
        'quality = "auto"\nmax_error = 0.2\n'
        + SCENE.replace("specular = [0.5, 0.5, 0.5]\n", "specular = [0.5, 0.5, 0.5]\n" + mirror)
        + '[[objects]]\nprimitive = "box"\nsize = [6, 0.2, 6]\nposition = [0, -1.5, 0]\n'
    )
    assert main(["render", str(path), "-o", str(tmp_path / "a.png"), "--json", str(tmp_path / "a.json")]) == 0
    captured = capsys.readouterr()
    (choice,) = json.loads((tmp_path / "a.json").read_text())["stats"]["auto"]
    (line,) = [line for line in captured.out.splitlines() if line.startswith('quality = "auto"')]
    assert f"rendered with {choice['method']} at cube size {choice['cube_size']}" in line
    assert f"measured MAE {choice['measured_error']:.4f}" in line and "budget 0.2" in line
    assert ("replaces the scene's method 'classic'" in line) == (choice["method"] != "classic")
    assert 'quality = "auto"' in captured.err  # the calibration's progress


def test08_devices_prints_each_profile_and_its_fitted_knobs(capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "profile: native float x" in out and "fitted: shade_lanes=" in out


def test08b_devices_prints_a_stand_in_and_refuses_a_wider_class(capsys, monkeypatch, stand_in):
    monkeypatch.setenv("CLREFLECT_CPU_CLASS", "sse")
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert f"ISA {stand_in.stand_in} (" in out and "fitted: shade_lanes=4 " in out
    own = stand_in.profile.stand_in_on
    monkeypatch.setenv("CLREFLECT_CPU_CLASS", "avx512")
    if own != "avx512":
        assert main(["devices"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"'avx512': wider than this CPU, which has {own} (" in err


def test09_verbose_prints_kept_compiler_output(capsys, monkeypatch):
    """-v prints each non-empty build log kept by the host (silent builds print nothing)."""
    from clreflect.host import program

    monkeypatch.setitem(program.build_logs, "probe.cl", "warning: probe")
    assert main(["devices", "-v"]) == 0
    assert "compiler output of probe.cl:\nwarning: probe" in capsys.readouterr().err
