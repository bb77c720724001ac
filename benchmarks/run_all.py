"""Run the benchmark scripts ``benchmarks/bench_*.py`` in turn (``make bench``).

    python benchmarks/run_all.py [NAME ...] [-- SCRIPT-ARGS ...]

Names select scripts by substring (``ppo``, ``dsprites``); arguments after ``--``
are passed to every selected script (e.g. ``-- --quick``). Each script prints
its own table of ratios against a peer run in the same process and writes it
under ``benchmarks/results/``.
"""

import runpy
import sys
from pathlib import Path

args = sys.argv[1:]
names, passthrough = (
    (args[: args.index("--")], args[args.index("--") + 1 :]) if "--" in args else (args, [])
)
here = Path(__file__).resolve().parent
scripts = sorted(here.glob("bench_*.py"))
selected = [s for s in scripts if not names or any(n in s.name for n in names)]
if not selected:
    sys.exit(f"no benchmark matches {names}; available: {[s.name for s in scripts]}")
for script in selected:
    print(f"\n=== {script.name} {' '.join(passthrough)} ===", flush=True)
    sys.argv = [str(script), *passthrough]
    runpy.run_path(str(script), run_name="__main__")
