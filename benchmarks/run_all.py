"""Run every benchmark script ``benchmarks/bench_*.py`` in turn (``make bench``).

Each script prints its own table of ratios against a peer run in the same
process and writes it under ``benchmarks/results/``.
"""

import runpy
import sys
from pathlib import Path

here = Path(__file__).resolve().parent
scripts = sorted(here.glob("bench_*.py"))
selected = [s for s in scripts if not sys.argv[1:] or any(a in s.name for a in sys.argv[1:])]
if not selected:
    sys.exit(f"no benchmark matches {sys.argv[1:]}; available: {[s.name for s in scripts]}")
for script in selected:
    print(f"\n=== {script.name} ===", flush=True)
    runpy.run_path(str(script), run_name="__main__")
