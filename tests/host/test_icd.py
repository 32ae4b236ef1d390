"""The environment's own OpenCL runtimes (clreflect.host.icd, `clreflect setup-icd`): ICD
files written inside a prefix, the loader's OCL_ICD_FILENAMES composed from them, and, where
Intel's runtimes are installed and registered, every implementation visible together."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from clreflect.cli import main
from clreflect.host import icd

PLACEHOLDER = "/opt/anaconda1anaconda2anaconda3/lib"


def fake_prefix(tmp_path: Path, libraries=("libintelocl.so", "libintelocl_emu.so")) -> Path:
    """A prefix laid out as Intel's wheels leave it: libraries in lib/, ICD files naming the
    unrelocated build prefix."""
    (tmp_path / "lib").mkdir()
    for library in libraries:
        (tmp_path / "lib" / library).write_bytes(b"")
    vendors = icd.vendors_dir(tmp_path)
    vendors.mkdir(parents=True)
    for name, library in icd.INTEL_ICDS.items():
        (vendors / name).write_text(f"{PLACEHOLDER}/{library}\n")
    return tmp_path


def test_writes_one_icd_per_library_present(tmp_path):
    prefix = fake_prefix(tmp_path, libraries=("libintelocl_emu.so",))
    written = icd.write_environment_icds(prefix)
    assert written == [icd.vendors_dir(prefix) / "intel-fpga_emu.icd"]
    assert written[0].read_text() == f"{prefix.resolve() / 'lib' / 'libintelocl_emu.so'}\n"
    # The CPU runtime's library is absent, so its wheel's file still names the placeholder.
    assert icd.stale_icds(prefix) == [
        f"{icd.vendors_dir(prefix) / 'intel-cpu.icd'}: names "
        f"{PLACEHOLDER}/libintelocl.so, which does not exist; run 'clreflect setup-icd'"
    ]


def test_no_runtime_is_one_clear_error(tmp_path):
    with pytest.raises(icd.IcdError, match=r"no Intel OpenCL runtime in .*clreflect\[intel\]"):
        icd.write_environment_icds(tmp_path)
    assert not icd.vendors_dir(tmp_path).exists()


def test_filenames_add_only_existing_unlisted_libraries(tmp_path):
    prefix = fake_prefix(tmp_path)
    folder = icd.vendors_dir(prefix)
    assert icd.icd_filenames({}, folder) is None  # placeholders only: nothing to load
    icd.write_environment_icds(prefix)
    cpu, emu = (str(prefix.resolve() / "lib" / name) for name in ("libintelocl.so", "libintelocl_emu.so"))
    assert icd.icd_filenames({}, folder) == f"{cpu}:{emu}"
    assert icd.icd_filenames({"OCL_ICD_FILENAMES": "/x/libother.so"}, folder) == f"/x/libother.so:{cpu}:{emu}"
    assert icd.icd_filenames({"OCL_ICD_FILENAMES": f"{emu}:{cpu}"}, folder) is None
    # A user who points the loader's vendor folder at this one already loads its files.
    assert icd.icd_filenames({"OCL_ICD_VENDORS": str(folder)}, folder) is None


def test_cli_setup_icd(tmp_path, monkeypatch, capsys):
    prefix = fake_prefix(tmp_path)
    monkeypatch.setattr(sys, "prefix", str(prefix))
    assert main(["setup-icd"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and all(line.startswith("wrote ") for line in out)
    assert icd.stale_icds(prefix) == []
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.setattr(sys, "prefix", str(empty))
    assert main(["setup-icd"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "clreflect[intel]" in err[0]


REGISTERED = [library for _, library in icd.read_icds(icd.vendors_dir()) if library.is_file()]


@pytest.mark.skipif(
    not REGISTERED,
    reason="no registered runtime in this environment (pip install 'clreflect[intel]' && clreflect setup-icd)",
)
def test_registered_runtimes_appear_beside_pip_pocl():
    """In a fresh process (the loader reads its environment once), importing clreflect.host
    before the first OpenCL call makes the environment's runtimes appear, and pip's PoCL
    (found through pyopencl's own ICD folder) stays."""
    probe = (
        "import clreflect.host, pyopencl as cl; "
        "print('\\n'.join(p.name + ' | ' + p.version for p in cl.get_platforms()))"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("OCL_ICD_FILENAMES", "OCL_ICD_VENDORS")}
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    names = result.stdout
    assert "PoCL 3.0" in names
    if any(library.name == "libintelocl.so" for library in REGISTERED):
        assert "Intel(R) OpenCL |" in names
    if any(library.name == "libintelocl_emu.so" for library in REGISTERED):
        assert "Intel(R) FPGA Emulation Platform for OpenCL(TM) | OpenCL 1.2" in names
