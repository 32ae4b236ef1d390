"""Reproduces the README's benchmark: `clreflect bench` on a standard scene, table + JSON.

Usage: .venv/bin/python bench/bench_render.py [SCENE] [--device NAME]
(SCENE: standard (default), heavy, default, mirror_sphere, flat_mirror, mirror_cube or a .toml).
Writes bench_<scene>.json beside the current directory's files.
"""

import sys

from clreflect.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    scene = args.pop(0) if args and not args[0].startswith("-") else "standard"
    sys.exit(main(["bench", "--scene", scene, "--json", f"bench_{scene.replace('/', '_')}.json", *args]))
