"""Mend the provenance of the stored run files in place, so that a reader can reuse it.

Two things in ``data/`` could not be reused as written:

- a command that names a path on the machine that trained the run (``--checkpoint
  /work/ckpt/vae_beta1.ckpt``), or a module that no longer exists. Where the run's stored
  configuration is the registry's (:data:`thesis_rl.repro.settings.SETTINGS`) for its
  experiment, variant and scale, the command becomes the ``thesis-rl run`` command that
  regenerates it; otherwise its paths are made relative (inside the checkout) or reduced to
  their file name (outside it, where they meant nothing to anyone else).
- a model's ``meta["weights"]`` that names the file the weights were first saved as, not the
  one stored beside it (``vae_beta1.pt`` for ``vae_beta1_book_s0.pt``); where the weights are
  not stored at all, the key goes. Every stored weights file gets its ``weights_sha256``, which
  the sweep's done-detection checks.

Each mended file keeps what it was in ``meta["mended"]`` (what changed, from what, when and
why) and gets its checksum recomputed; files needing nothing are left byte for byte. Running
it again changes nothing::

    .venv/bin/python tools/mend_provenance.py            # mend data/
    .venv/bin/python tools/mend_provenance.py --check    # exit 1 if a file still needs it
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

from thesis_rl.core import results
from thesis_rl.core.results import file_sha256, project_root

WHY = "provenance made reusable on another machine"


def _portable_paths(command: str) -> str:
    """Paths inside the checkout made relative, others reduced to their file name."""
    root = project_root().resolve()
    out = []
    for arg in command.split(" "):
        if arg.startswith("/"):
            p = Path(arg)
            try:
                arg = p.resolve().relative_to(root).as_posix()
            except ValueError:
                arg = p.name
        out.append(arg)
    return " ".join(out)


def _registry_command(path: Path, meta: dict[str, Any]) -> str | None:
    """The ``thesis-rl run`` command whose configuration is the stored one, or ``None``."""
    from thesis_rl.repro.experiments import parse_run_file
    from thesis_rl.repro.settings import setting

    if meta.get("config_type") != "GenerativeConfig" or path.parent.name != "dsprites":
        return None
    from thesis_rl.representation.generative.model import GenerativeConfig

    try:
        variant, scale, seed = parse_run_file(path)
        stored = GenerativeConfig.from_dict(meta["config"])
        registry = setting(f"dsprites/{variant}", scale)
    except (ValueError, KeyError):
        return None
    if dataclasses.asdict(stored) != dataclasses.asdict(registry) or meta.get("seed") != seed:
        return None
    return f"thesis-rl run dsprites --scale {scale} --seeds {seed} --variant {variant}"


def mend(path: Path) -> dict[str, Any] | None:
    """The mended document of the run file at ``path``, or ``None`` if it needs nothing."""
    doc = results._read_run_file(path)
    meta = doc["meta"]
    changes: list[dict[str, Any]] = []
    command = meta.get("command", "")
    if "/" in command and any(a.startswith("/") for a in command.split(" ")):
        new = _registry_command(path, meta) or _portable_paths(command)
        changes.append({"field": "command", "was": command, "now": new})
        meta["command"] = new
    name = meta.get("weights")
    if name:
        stem_pt = Path(results.run_stem(path) + ".pt")
        if not (path.parent / name).is_file() and stem_pt.is_file():
            changes.append({"field": "weights", "was": name, "now": stem_pt.name})
            meta["weights"] = name = stem_pt.name
        if not (path.parent / name).is_file():
            changes.append({"field": "weights", "was": name, "now": None, "note": "not stored"})
            meta.pop("weights")
            meta.pop("weights_sha256", None)
        elif "weights_sha256" not in meta:
            sha = file_sha256(path.parent / name)
            changes.append({"field": "weights_sha256", "was": None, "now": sha})
            meta["weights_sha256"] = sha
    if not changes:
        return None
    stamp = time.strftime("%Y-%m-%d", time.gmtime())
    meta.setdefault("mended", []).append({"on": stamp, "why": WHY, "changes": changes})
    doc["sha256"] = results._checksum(meta, doc["table"])
    return doc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=str(project_root() / "data"))
    parser.add_argument("--check", action="store_true", help="report, change nothing")
    args = parser.parse_args(argv)
    todo = 0
    data = Path(args.data)
    for path in sorted({p for pattern in ("*.json", "*.json.gz") for p in data.rglob(pattern)}):
        try:
            results.load_run(path)
        except results.RunFileError:
            continue  # not a run file (a trials table, a resume log)
        doc = mend(path)
        if doc is None:
            continue
        todo += 1
        fields = ", ".join(c["field"] for c in doc["meta"]["mended"][-1]["changes"])
        print(f"{'needs mending' if args.check else 'mended'}: {path} ({fields})")
        if not args.check:
            results.load_run(results.write_run_document(path, doc))  # it validates
    print(f"{todo} run file(s) {'need mending' if args.check else 'mended'}")
    return 1 if args.check and todo else 0


if __name__ == "__main__":
    sys.exit(main())
