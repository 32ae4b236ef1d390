"""Reproduces the README's speed-vs-accuracy chart: `clreflect bench sweep` into docs/.

Usage: .venv/bin/python bench/bench_sweep.py [SCENE ...] [--max-error E] [--min-time S]
(default: the three mirror scenes and standard). Writes docs/sweep.png, .csv and .json.
"""

import sys

from clreflect.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "sweep", "--out-dir", "docs", *sys.argv[1:]]))
