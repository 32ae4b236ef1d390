"""The `clreflect` command line: render a scene file (or the built-in default scene)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .image import check_output_path
from .scene import SceneError


def _render(args) -> int:
    from .render import Renderer
    from .scenefile import load_scene
    from .scenes import default_scene_path

    out = check_output_path(args.output)
    scene_path = Path(args.scene) if args.scene else default_scene_path()
    scene = load_scene(scene_path)
    renderer = Renderer(device=args.device)
    image = renderer.render(scene)
    image.save(out)
    cam = scene.camera
    print(f"{scene_path.name}: {cam.width}x{cam.height}, {scene.num_tris} triangles, "
          f"{len(renderer.pipeline.packed.probes)} cube maps on {renderer.device}")
    print(image.timing_table())
    print(f"wrote {out}")
    return 0


def _figure(args) -> int:
    from . import figures

    out = check_output_path(args.output or f"figure{args.number}.png")
    make = {"6": figures.figure6, "7": figures.figure7}[args.number]
    make(out)
    print(f"wrote {out}")
    return 0


def _devices(_args) -> int:
    from .host.device import describe_all

    for row in describe_all():
        print(row)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="clreflect", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("render", help="render a scene file to .png (8-bit sRGB) or .npy (linear float32)")
    p.add_argument("scene", nargs="?", help="scene .toml file (default: the built-in default scene)")
    p.add_argument("-o", "--output", default="clreflect.png", help="output .png or .npy (default: %(default)s)")
    p.add_argument("--device", help="OpenCL device name substring (default: CLREFLECT_DEVICE, else PoCL CPU)")
    p.set_defaults(run=_render)
    p = sub.add_parser("figure", help="reproduce a figure of paper 1 (6: flat mirror, uncorrected vs "
                                      "corrected; 7: increasing reflection intensity)")
    p.add_argument("number", choices=("6", "7"))
    p.add_argument("-o", "--output", help="output .png (default: figureN.png)")
    p.set_defaults(run=_figure)
    p = sub.add_parser("devices", help="list OpenCL devices")
    p.set_defaults(run=_devices)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except SceneError as exc:
        print(f"clreflect: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # device and build errors carry their own explanation
        print(f"clreflect: error: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
