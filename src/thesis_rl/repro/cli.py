"""The ``thesis-rl`` command line: list and run the experiments, sweep grids, print the scorecard.

::

    thesis-rl list                                         # the experiments and their variants
    thesis-rl run ppo --scale paper --seeds 0-4            # one experiment, every variant x seed
    thesis-rl sweep dyna_maze bandit --seeds 0-9           # a grid, local processes on all cores
    thesis-rl sweep ppo --backend ray --address auto       # the same grid on a Ray cluster
    thesis-rl claims                                       # the reproduction scorecard

Every run writes one run file ``<out-dir>/<experiment>/<variant>_<scale>_s<seed>.json``.
Runs whose file exists and validates are skipped, and long runs checkpoint, so an interrupted
``run`` or ``sweep`` is finished by running the same command again. Bad input (an unknown
experiment, scale or variant, malformed seeds) exits with status 2 and a one-line message.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from thesis_rl.core.scale import SCALES, get_scale
from thesis_rl.repro import experiments
from thesis_rl.repro.settings import SETTINGS

EXIT_USAGE, EXIT_FAILED = 2, 1


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,3,7"``; ``"0-2,9"``; ``"5"``. Ranges include both ends.

    Seeds lie in 0 .. 2**32 - 1 (what NumPy and gymnasium seed with), and one call names at
    most :data:`~thesis_rl.repro.sweep.MAX_TASKS` of them, checked before any is listed."""
    from thesis_rl.core.schema import SEED_LIMIT
    from thesis_rl.repro.sweep import MAX_TASKS

    bounds: list[tuple[int, int]] = []
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo) if len(lo) <= 20 else SEED_LIMIT
            b = (int(hi) if len(hi) <= 20 else SEED_LIMIT) if sep else a
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"invalid seeds {text!r}: use N, A-B (inclusive) or a comma list "
                "such as 0-4 or 0,3,7"
            ) from None
        if a < 0 or b < a:
            raise argparse.ArgumentTypeError(f"invalid seed range {part!r}: need 0 <= A <= B")
        if b >= SEED_LIMIT:
            raise argparse.ArgumentTypeError(
                f"invalid seed {part!r}: seeds go from 0 to 2**32 - 1 = {SEED_LIMIT - 1}"
            )
        bounds.append((a, b))
    count = sum(b - a + 1 for a, b in bounds)
    if count > MAX_TASKS:
        raise argparse.ArgumentTypeError(
            f"seeds {text!r} name {count:,} seeds; one call runs at most {MAX_TASKS:,}"
        )
    seeds = [s for a, b in bounds for s in range(a, b + 1)]
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds {text!r} name a seed twice")
    return tuple(seeds)


def experiment_name(text: str) -> str:
    try:
        experiments.get(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return n


def _grid_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scale",
        choices=SCALES,
        default=None,
        help="smoke | book | paper (default: $THESIS_RL_SCALE, else book)",
    )
    p.add_argument(
        "--seeds",
        type=parse_seeds,
        default=None,
        help="seeds, e.g. 0-4 or 0,3,7 (default: the experiment's seeds at that scale)",
    )
    p.add_argument(
        "--variant",
        action="append",
        default=None,
        help="run only this variant (repeatable; see `thesis-rl list`)",
    )
    p.add_argument("--out-dir", default="runs", help="where run files go (default: ./runs)")
    p.add_argument(
        "--workers", type=positive_int, default=None, help="parallel runs (default: all cores)"
    )
    p.add_argument(
        "--population",
        type=positive_int,
        default=1,
        metavar="K",
        help="run up to K seeds of a variant in one process with batched networks, where the "
        "experiment supports it (ppo, dyna_ppo); each run equals its separate run bit for bit "
        "(default: 1, one process per run)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print the runs and whether each is done; run nothing",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--wait",
        action="store_true",
        help="wait for a run that another process is doing, instead of skipping it",
    )


def version_text() -> str:
    """``thesis-rl 0.1.0 (commit abc1234)``: the package's version, and the checkout's commit
    where it runs from one."""
    from importlib import metadata

    from thesis_rl.core.results import git_commit

    try:
        version = metadata.version("thesis-rl")
    except metadata.PackageNotFoundError:
        version = "unknown"
    commit = git_commit()
    return f"thesis-rl {version}" + (f" (commit {commit[:12]})" if commit else "")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="thesis-rl",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=version_text())
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="{list,run,sweep,claims,report}"
    )
    p_list = sub.add_parser("list", help="the experiments, their variants and default seeds")
    p_list.add_argument("--scale", choices=SCALES, default=None)

    p_run = sub.add_parser("run", help="run one experiment: every variant x seed (resumes)")
    p_run.add_argument(
        "experiment", type=experiment_name, help="an experiment name from `thesis-rl list`"
    )
    _grid_arguments(p_run)

    p_sweep = sub.add_parser("sweep", help="a grid of experiments x seeds, local processes or Ray")
    p_sweep.add_argument("experiments", type=experiment_name, nargs="+", metavar="experiment")
    _grid_arguments(p_sweep)
    p_sweep.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local processes (default) or a Ray cluster (needs the 'ray' extra)",
    )
    p_sweep.add_argument(
        "--address",
        default=None,
        help="Ray cluster address, e.g. auto or ray://HOST:10001 (default: a local Ray instance)",
    )

    p_claims = sub.add_parser("claims", help="the reproduction scorecard in the terminal")
    p_claims.add_argument(
        "--dir",
        default=None,
        help="claims folder (default: $THESIS_RL_CLAIMS_DIR, "
        "./_claims or the _build/claims that make test / make book write)",
    )
    p_claims.add_argument("--format", choices=("table", "csv", "json"), default="table")

    p_report = sub.add_parser(
        "report", help="the replication report's abstract and verdict table in the terminal"
    )
    p_report.add_argument(
        "--dir", default=None, help="claims folder (default: as for thesis-rl claims)"
    )
    return parser


# ----------------------------------------------------------------------------- commands
def cmd_list(args) -> int:
    scale = get_scale(args.scale)
    print(f"experiments (variants and default seeds at scale {scale!r}):\n")
    for name, exp in experiments.REGISTRY.items():
        variants = exp.variants(scale)
        seeds = sorted({s for v in variants for s in exp.default_seeds(scale, v)})
        seed_text = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
        if exp.variant_seeds is not None:
            seed_text += " (per variant)"
        print(f"  {name:<18} {exp.where:<30} {exp.description}")
        print(f"  {'':<18} variants: {', '.join(variants)}; seeds: {seed_text}\n")
    print("settings the chapters read (thesis_rl.repro.settings.setting(NAME)):\n")
    for name, s in SETTINGS.items():
        print(f"  {name:<26} {s.where}")
    print("\nrun one with: thesis-rl run NAME --scale smoke --seeds 0")
    return 0


def _tasks(names, args):
    scale = get_scale(args.scale)
    out = []
    for name in names:
        variants = args.variant
        if (
            variants and len(names) > 1
        ):  # in a sweep, a variant applies to the experiments that have it
            variants = [v for v in variants if v in experiments.get(name).variants(scale)] or None
            if variants is None:
                continue
        out += experiments.tasks(name, scale, args.seeds, args.out_dir, variants)
    if not out:
        raise ValueError(f"no experiment among {names} has variant(s) {args.variant}")
    return out


def _run_grid(tasks, args, backend: str = "local", address: str | None = None) -> int:
    from thesis_rl.repro.sweep import is_done, run_sweep, seed_major

    tasks = seed_major(tasks)  # every arm's seed s before any arm's seed s + 1
    if args.dry_run:
        for t in tasks:
            print(f"{'done' if is_done(t) else 'todo'}  {t.out}")
        return 0
    from thesis_rl.repro.sweep import check_writable

    check_writable(tasks)  # before any work: an unwritable --out-dir loses nothing
    n_done = sum(is_done(t) for t in tasks)
    print(
        f"{len(tasks)} runs ({n_done} already done, skipped) -> {args.out_dir}/ "
        f"[backend: {backend}]",
        file=sys.stderr,
    )
    if getattr(args, "population", 1) > 1:
        from thesis_rl.repro.experiments import populations
        from thesis_rl.repro.sweep import set_aside_corrupt

        todo = [t for t in tasks if not is_done(t)]
        for t in todo:  # a group task checks only its first run file; set every corrupt one aside
            aside = set_aside_corrupt(t)
            if aside is not None:
                print(f"{t.out}: corrupt run file moved to {aside.name}", file=sys.stderr)
        tasks = populations(todo, args.population)
        print(
            f"as {len(tasks)} processes (populations of up to {args.population})", file=sys.stderr
        )
    report = run_sweep(
        tasks,
        workers=args.workers,
        progress=not args.quiet,
        backend=backend,
        address=address,
        wait=getattr(args, "wait", False),
    )
    busy = f", busy elsewhere {len(report.busy)}" if report.busy else ""
    print(
        f"finished {len(report.finished)}, skipped {len(report.done_before)}, "
        f"failed {len(report.failed)}{busy}"
    )
    for out, err in sorted(report.failed.items()):
        last = err.strip().splitlines()[-1] if err.strip() else "unknown error"
        print(f"FAILED {out}: {last}", file=sys.stderr)
    if report.failed:
        print(
            "rerun the same command to retry the failed runs (finished ones are skipped)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return 0


def cmd_run(args) -> int:
    return _run_grid(_tasks([args.experiment], args), args)


def cmd_sweep(args) -> int:
    if args.address is not None and args.backend != "ray":
        raise ValueError("--address needs --backend ray")
    return _run_grid(
        _tasks(list(dict.fromkeys(args.experiments)), args), args, args.backend, args.address
    )


def _newest_record(d: Path) -> float:
    return max((p.stat().st_mtime for p in d.glob("*.json")), default=0.0)


def _claims_dir(arg: str | None) -> Path:
    """The claims folder to read: ``--dir``, else ``$THESIS_RL_CLAIMS_DIR``, else of the folders
    that builds write (``./_claims``, ``build/claims`` of ``make test``, ``_build/claims/<key>/``
    of ``make book``) the one whose newest record is the most recent."""
    from thesis_rl.core.results import project_root
    from thesis_rl.repro.claims import ENV_VAR

    if arg:
        return Path(arg)
    if os.environ.get(ENV_VAR):
        return Path(os.environ[ENV_VAR])
    candidates = []
    for base in dict.fromkeys((Path.cwd(), project_root())):
        candidates += [base / "_claims", base / "build" / "claims", base / "_build" / "claims"]
        keyed = base / "_build" / "claims"
        candidates += [d for d in keyed.glob("*/")] if keyed.is_dir() else []
    found = [d for d in candidates if d.is_dir() and any(d.glob("*.json"))]
    if not found:
        return Path.cwd() / "_claims"
    return max(found, key=_newest_record)


def _build_line(directory: Path, recs) -> str:
    """The first line of ``thesis-rl claims``: which build's records it read."""
    import time as _time
    from collections import Counter

    from thesis_rl.repro.claims import build_scale

    scale = build_scale(directory)
    when = _time.strftime("%Y-%m-%d %H:%M", _time.localtime(_newest_record(directory)))
    runs = ", ".join(f"{n} at {s}" for s, n in sorted(Counter(c.scale for c in recs).items()))
    built = f"a {scale}-scale build" if scale else "a build of unrecorded scale"
    return f"claims of {built}, written {when}, from {directory} (their runs: {runs})"


def cmd_claims(args) -> int:
    import json
    import textwrap

    from thesis_rl.core import stats
    from thesis_rl.repro import claims

    directory = _claims_dir(args.dir)
    recs = claims.load_all(directory) if directory.is_dir() else []
    if not recs:
        print(
            f"thesis-rl: no claim records in {directory}; `make test` or `make book` writes them "
            "(to _build/claims), or pass --dir",
            file=sys.stderr,
        )
        return EXIT_FAILED
    print(_build_line(directory, recs), file=sys.stderr if args.format != "table" else sys.stdout)
    if args.format != "table":
        from thesis_rl.repro import scorecard

        frame = scorecard.table(directory)
        if args.format == "csv":
            frame.to_csv(sys.stdout, index=False)
        else:
            print(json.dumps(frame.to_dict(orient="records"), indent=1))
        return 0
    from collections import Counter

    width = max(
        60,
        min(os.get_terminal_size(sys.stdout.fileno()).columns if sys.stdout.isatty() else 100, 140),
    )
    checks = claims.checks_of(recs)
    counts = Counter(claims.verdict(c, checks) for c in recs)
    print(f"{len(recs)} claims: " + ", ".join(f"{n} {v}" for v, n in sorted(counts.items())))
    chapter = None
    for c in recs:
        ch = c.id.split(".")[0]
        if ch != chapter:
            chapter = ch
            print(f"\n== {ch} " + "=" * (width - len(ch) - 4))
        unit = f" {c.unit}" if c.unit else ""
        thesis = f"thesis {c.thesis_value:g}{unit}; " if c.thesis_value is not None else ""
        print(f"{c.id}  [{claims.verdict(c, checks).upper()}]  ({c.source}, {c.scale} scale)")
        print(textwrap.fill(c.statement, width, initial_indent="    ", subsequent_indent="    "))
        kind = stats.interval_kind(c.ours)
        print(
            f"    {thesis}ours {c.ours.value:.4g}{unit} "
            f"[{c.ours.low:.4g}, {c.ours.high:.4g}], n = {c.ours.n}" + (f", {kind}" if kind else "")
        )
        if c.identical:
            print(
                textwrap.fill(
                    c.identical, width, initial_indent="    = ", subsequent_indent="      "
                )
            )
        print(
            textwrap.fill(
                claims.verdict_label(c, checks),
                width,
                initial_indent="    -> ",
                subsequent_indent="       ",
            )
        )
    return 0


def cmd_report(args) -> int:
    """The replication report (``make report`` writes it whole, as HTML and PDF) for a reader
    without a browser: its abstract and the headline claims' verdicts."""
    from thesis_rl.repro import replication, replication_html

    directory = _claims_dir(args.dir)
    try:
        article = replication.gather(directory, None)
    except replication.BuildMissing as exc:
        print(f"thesis-rl: {exc}; or pass --dir", file=sys.stderr)
        return EXIT_FAILED
    print(_build_line(directory, list(article.claims)))
    print(replication_html.to_text(article), end="")
    return 0


COMMANDS = {
    "list": cmd_list,
    "run": cmd_run,
    "sweep": cmd_sweep,
    "claims": cmd_claims,
    "report": cmd_report,
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``thesis-rl``; returns the exit status (2: bad input, 1: a run failed)."""
    from thesis_rl.core.optional import MissingDependency

    parser = build_parser()
    args = parser.parse_args(argv)  # bad flags: argparse prints usage and exits with 2
    try:
        return COMMANDS[args.command](args)
    except BrokenPipeError:
        # the reader stopped reading (`thesis-rl list | head -3`): stop quietly, as cat does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except MissingDependency as exc:
        print(f"thesis-rl: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, OSError) as exc:
        # bad input found after parsing (a variant, a config value, a claims file, an
        # output folder that cannot be written): reported before any run starts
        print(f"thesis-rl {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(
            "\nthesis-rl: interrupted; run the same command again to resume "
            "(finished runs are kept)",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
