"""The host runtime: the only code in clreflect that imports pyopencl.

Importing it registers the OpenCL runtimes installed inside this Python environment (`icd`)
with the ICD loader, which must happen before the process's first OpenCL call.
"""

from .icd import register_environment_icds

register_environment_icds()
