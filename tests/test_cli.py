"""The command line: same results as the API, clear errors, nothing written on failure."""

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


@pytest.mark.parametrize("text, message", [
    (SCENE.replace("fov_y = 50", "fov_y = 180"), "camera.fov_y"),
    (SCENE.replace("width = 48", "width = 0"), "camera.width"),
    (SCENE.replace("radius = 1.0", "radius = 1.0\nshiny = 3"), "shiny"),
    (SCENE.replace("color = [0.8, 0.2, 0.2]", "color = [0.8, nan, 0.2]"), "color"),
    (SCENE.replace("color = [0.8, 0.2, 0.2]", "color = [0.8, 0.2]"), "color"),
    (SCENE.replace('primitive = "sphere"\nradius = 1.0', 'mesh = "missing.obj"'), "missing.obj"),
])
def test02_bad_scene_names_the_problem_and_writes_nothing(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out.png"
    assert main(["render", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and message in err
    assert list(tmp_path.iterdir()) == [path]


def test03_bad_output_path_is_refused_before_rendering(tmp_path, capsys):
    assert main(["render", "-o", str(tmp_path / "out.jpg")]) == 2
    assert "out.jpg" in capsys.readouterr().err
    assert main(["render", "-o", str(tmp_path / "nowhere" / "out.png")]) == 2
    assert not any(tmp_path.iterdir())


def test04_default_scene_from_a_fresh_process(tmp_path):
    out = tmp_path / "default.png"
    done = subprocess.run([sys.executable, "-m", "clreflect", "render", "-o", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert PILImage.open(out).size == (640, 480)
    for stage in ("vertex", "setup", "bin", "raster", "shade", "output"):
        assert stage in done.stdout


def test05_devices_prints_each_profile_and_its_fitted_knobs(capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "profile: native float x" in out and "fitted: shade_lanes=" in out


def test06_verbose_prints_kept_compiler_output(capsys, monkeypatch):
    """-v prints each non-empty build log kept by the host (silent builds print nothing)."""
    from clreflect.host import program

    monkeypatch.setitem(program.build_logs, "probe.cl", "warning: probe")
    assert main(["-v", "devices"]) == 0
    assert "compiler output of probe.cl:\nwarning: probe" in capsys.readouterr().err
