"""OpenCL implementations installed inside this Python environment (e.g. `clreflect[intel]`).

pyopencl's ICD loader (ocl-icd) finds platforms in three places: the ICD files of the vendor
folder (`/etc/OpenCL/vendors`, where Debian's pocl-opencl-icd puts its file, unless
`OCL_ICD_VENDORS` names another folder, which then *replaces* it), pip's PoCL through
`pyopencl/.libs/pocl.icd` (found from `PYOPENCL_HOME`, which pyopencl sets on import, whatever
the vendor folder), and the libraries listed in `OCL_ICD_FILENAMES`, loaded *in addition* to
both. Intel's wheels install their ICD files in `<environment>/etc/OpenCL/vendors`, naming the
libraries under an unrelocated build prefix (`/opt/anaconda1anaconda2anaconda3/lib/...`);
`write_environment_icds` rewrites them to name this environment's `lib/` (the command
`clreflect setup-icd`), and `register_environment_icds` (run on importing `clreflect.host`)
appends the libraries those files name to this process's `OCL_ICD_FILENAMES`. So every
implementation stays visible together, and nothing from the system folder is copied.

The loader reads its environment once, at the first platform query of the process: this must
run before anything calls into OpenCL (importing pyopencl alone does not).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# ICD file name (as Intel's wheels name it) -> the library it registers, under <prefix>/lib.
INTEL_ICDS = {
    "intel-cpu.icd": "libintelocl.so",  # intel-opencl-rt: Intel's CPU runtime
    "intel-fpga_emu.icd": "libintelocl_emu.so",  # intel-opencl-fpga-emu-rt: the FPGA emulator
}


class IcdError(RuntimeError):
    """The environment's OpenCL runtimes cannot be registered."""


def vendors_dir(prefix: str | os.PathLike | None = None) -> Path:
    """The environment's own ICD folder: `<prefix>/etc/OpenCL/vendors` (prefix: sys.prefix)."""
    return Path(prefix if prefix is not None else sys.prefix) / "etc" / "OpenCL" / "vendors"


def write_environment_icds(prefix: str | os.PathLike | None = None) -> list:
    """Writes one ICD file per Intel runtime library present in `<prefix>/lib`, naming it by
    its absolute path; returns the written paths. Raises IcdError when none is installed."""
    root = Path(prefix if prefix is not None else sys.prefix).resolve()
    present = {icd: root / "lib" / library for icd, library in INTEL_ICDS.items() if (root / "lib" / library).is_file()}
    if not present:
        raise IcdError(
            f"no Intel OpenCL runtime in {root / 'lib'} ({', '.join(INTEL_ICDS.values())} missing); "
            "install them with: pip install 'clreflect[intel]' (x86_64 Linux only)"
        )
    folder = vendors_dir(root)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for icd, library in present.items():
        path = folder / icd
        path.write_text(f"{library}\n")
        written.append(path)
    return written


def read_icds(folder: Path) -> list:
    """(ICD file, the library path it names) for every `.icd` file in `folder`, sorted."""
    if not folder.is_dir():
        return []
    return [(path, Path(path.read_text().strip())) for path in sorted(folder.glob("*.icd"))]


def stale_icds(prefix: str | os.PathLike | None = None) -> list:
    """One line per ICD file of the environment whose library does not exist."""
    return [
        f"{icd}: names {library}, which does not exist; run 'clreflect setup-icd'"
        for icd, library in read_icds(vendors_dir(prefix))
        if not library.is_file()
    ]


def icd_filenames(environ: dict, folder: Path) -> str | None:
    """The value `OCL_ICD_FILENAMES` must have so that the loader also loads the libraries
    named by `folder`'s ICD files (those that exist, not already listed); None when it need
    not change, including when `OCL_ICD_VENDORS` already names `folder` itself."""
    vendors = environ.get("OCL_ICD_VENDORS")
    if vendors and Path(vendors).resolve() == folder.resolve():
        return None
    listed = [name for name in environ.get("OCL_ICD_FILENAMES", "").split(":") if name]
    extra = [str(library) for _, library in read_icds(folder) if library.is_file() and str(library) not in listed]
    return ":".join(listed + extra) if extra else None


def register_environment_icds() -> None:
    """Makes the loader of this process load the environment's own ICD libraries as well."""
    value = icd_filenames(os.environ, vendors_dir())
    if value is not None:
        os.environ["OCL_ICD_FILENAMES"] = value
