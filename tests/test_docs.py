"""The notebook example in docs/notebook.md runs as written, cell after cell."""

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "notebook.md"


def test01_notebook_cells_run(capsys):
    cells = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(cells) >= 4
    namespace = {}
    for cell in cells:
        exec(compile(cell, str(DOC), "exec"), namespace)
    out = capsys.readouterr().out
    for method in ("classic", "paper", "sphere", "box", "depth"):
        assert f"{method:<8} MAE" in out
    assert 'quality = "auto"' in out and "shade" in out
    assert namespace["strip"].size == (5 * 320, 240)
    assert {p.name for p in namespace["out"].iterdir()} == {"room.png", "room16.png", "room.jpg", "room.exr"}
