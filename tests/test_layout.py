"""The package's layout by role: who may import whom (the rules each subpackage's
`__init__` states), checked on the import statements of every module."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "clreflect"

# Subpackage (or top-level module) -> the parts of clreflect it must never import.
FORBIDDEN = {
    "scene": {"host", "io", "reference", "fpga", "bench", "studies", "render", "cli", "image", "settings"},
    "host": {"io", "reference", "fpga", "bench", "studies", "render", "cli"},
    "io": {"host", "reference", "fpga", "bench", "studies", "render", "cli"},
    "reference": {"host", "fpga", "bench", "studies", "cli"},
    "render": {"fpga", "studies", "bench", "cli"},
    "settings": {"host", "reference", "bench", "studies", "render", "cli"},
    "image": {"host", "reference", "fpga", "bench", "studies", "render", "cli"},
}


def imported_parts(path: Path):
    """(line, first part below clreflect) of every clreflect import in the module at `path`."""
    module = path.relative_to(PACKAGE.parent).with_suffix("").parts
    package = module[:-1] if module[-1] != "__init__" else module[:-1]
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(module if path.name == "__init__.py" else package)[: len(package) - node.level + 1]
                if path.name == "__init__.py":
                    base = list(module[:-1])[: len(module) - node.level]
                target = base + (node.module.split(".") if node.module else [])
            else:
                target = (node.module or "").split(".")
            if target and target[0] == "clreflect":
                names = [a.name for a in node.names]
                parts = [target[1]] if len(target) > 1 else names
                for part in parts:
                    yield node.lineno, part
        elif isinstance(node, ast.Import):
            for alias in node.names:
                target = alias.name.split(".")
                if target[0] == "clreflect" and len(target) > 1:
                    yield node.lineno, target[1]


def role_of(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("").parts
    return rel[0]


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_respect_the_roles(path):
    role = role_of(path)
    bad = [(line, part) for line, part in imported_parts(path) if part in FORBIDDEN.get(role, ())]
    assert not bad, f"{path.relative_to(PACKAGE)} ({role}) imports {bad}"


def test_only_host_imports_pyopencl():
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        mods = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        mods |= {
            (n.module or "").split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and not n.level
        }
        if "pyopencl" in mods:
            assert role_of(path) == "host", path


def test_every_subpackage_says_what_it_is():
    for init in PACKAGE.glob("*/__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and len(doc) > 40, f"{init} has no docstring saying what it is and who imports it"


# As if not installed: `import scipy` raises ImportError, importlib.util.find_spec gives None.
BLOCK_REFERENCE = """
import sys
for name in ("scipy", "rtree", "embreex"):
    sys.modules[name] = None
"""


def test_rendering_needs_no_reference_extra():
    """The core install (no scipy, rtree, embreex) renders the default scene, and
    quality = "auto" says in one line which extra it needs."""
    code = (
        BLOCK_REFERENCE
        + """
import dataclasses
import clreflect
from clreflect.io.scenefile import load_scene
from clreflect.scenes import default_scene_path
from clreflect.extras import MissingExtra
scene = load_scene(default_scene_path())
cam = dataclasses.replace(scene.camera, width=32, height=24)
small = dataclasses.replace(scene, camera=cam)
renderer = clreflect.Renderer()
image = renderer.render(small)
assert image.srgb.shape == (24, 32, 3)
try:
    renderer.render(dataclasses.replace(small, quality="auto"))
except MissingExtra as exc:
    print("MISSING", exc)
"""
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "MISSING" in out.stdout and "clreflect[reference]" in out.stdout, out.stdout


def test_importing_clreflect_stays_light():
    """`import clreflect` loads neither OpenCL nor the mesh library (trimesh, with scipy, takes
    about a second): they come with the first render and the first scene file."""
    code = "import sys, clreflect; print(sorted({'pyopencl', 'trimesh', 'scipy'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
