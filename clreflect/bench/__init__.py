"""The benchmark harness: per-stage throughput, roofline, the llvmpipe peer and the sweep.

`run_bench` / `format_report` (harness.py) time one scene; `sweep` (sweep.py) maps speed
against accuracy; `peer.GLPeer` renders the same scene with OpenGL on Mesa's llvmpipe.
Importing this package does not touch OpenCL or OpenGL.
"""

from .harness import REPORT_FIELDS, SCHEMA_VERSION, format_report, run_bench
from .scenes import BENCH_SCENES, load_bench_scene

__all__ = ["BENCH_SCENES", "REPORT_FIELDS", "SCHEMA_VERSION", "format_report", "load_bench_scene", "run_bench"]
