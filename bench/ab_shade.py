"""Side-by-side A/B of shade alone: two or more kernel trees, their shade launches alternating.

    python bench/ab_shade.py SCENE ROUNDS NAME=[dir:PATH,][opts:old|none,][class:CLASS,][KNOB:VALUE,...] ...

Variants as in bench/ab_kernels.py (the first is the reference). SCENE is a bench scene name, or
MIRROR_SCENE:METHOD (e.g. mirror_sphere:depth, 640 x 480, cube 256). Each variant renders the
scene three times, then every round re-enqueues each variant's shade launches of that frame
(the cube faces and the main view, on the variant's own buffers: shade only reads what the
frame left), variants in turn, the order reversed every round. Shade is most of a frame, but a
whole frame takes several times as long, so this gives more side-by-side pairs per minute
than ab_kernels.py on a loaded machine; the caches are as back-to-back shade launches leave
them, not as raster leaves them. Prints per variant the median shade time (faces + main) and
the medians of the per-round ratios to the first variant (all launches, main view, faces), and
the largest rgb difference of its frame against the first variant's.
"""

import statistics
import sys

import numpy as np
from ab_kernels import variant

from clreflect.bench.scenes import load_bench_scene
from clreflect.host.device import Device


def shade_launches(pipe) -> list:
    """Enqueues `pipe`'s shade launches of its last frame (each probe's faces, then the main
    view; no mip chains) and returns their device times in ms, the main view's last."""
    events = [ev for _, ev in pipe._enqueue_shade(None, cube_faces=True, mips=False)]
    pipe.device.queue.finish()
    return [(e.profile.end - e.profile.start) * 1e-6 for e in events]


def load_scene(spec: str):
    if ":" in spec:
        from clreflect.scenes.mirror import MIRROR_SCENES

        name, method = spec.split(":")
        return MIRROR_SCENES[name](256, method, width=640, height=480)
    return load_bench_scene(spec)[2]


def main():
    scene_spec, rounds = sys.argv[1], int(sys.argv[2])
    device = Device()
    scene = load_scene(scene_spec)
    variants = [variant(device, s) for s in sys.argv[3:]]
    images, times = {}, {n: [] for n, _ in variants}
    for n, p in variants:
        for _ in range(3):
            frame = p.render(scene)
        images[n] = frame.rgb.copy()
        shade_launches(p)
    for k in range(rounds):
        for n, p in variants if k % 2 == 0 else variants[::-1]:
            times[n].append(shade_launches(p))
    ref = variants[0][0]
    for n, _ in variants:
        ratio = statistics.median(sum(a) / sum(b) for a, b in zip(times[n], times[ref]))
        main_ratio = statistics.median(a[-1] / b[-1] for a, b in zip(times[n], times[ref]))
        faces = [(sum(a[:-1]), sum(b[:-1])) for a, b in zip(times[n], times[ref]) if len(a) > 1]
        faces_ratio = f"{statistics.median(a / b for a, b in faces):.3f}" if faces else "-"
        print(
            f"{n:>12}: shade {statistics.median(sum(t) for t in times[n]):8.2f} ms  ratio {ratio:.3f} "
            f"(main {main_ratio:.3f}, faces {faces_ratio})  max |rgb - {ref}| "
            f"{float(np.abs(images[n] - images[ref]).max()):.3g}"
        )


if __name__ == "__main__":
    main()
