"""Chapter 4.2's claims, assembled and recorded (``book/04b_carracing.md``): the page's readings
of the encoders, the probes, the forward model and the Fig. 4.9 runs go in, and every check and
claim comes out recorded, the checks before the claims that rest on them
(:func:`record_claims`).

The readings themselves are made where they are taught, on the page and in the sibling modules
(:mod:`~thesis_rl.repro.chapters.carracing_grid` for the codes,
:mod:`~thesis_rl.repro.chapters.carracing_checks` for the learner,
:mod:`~thesis_rl.repro.chapters.carracing_claims` for §4.4); this module only puts them
together in the order the findings rest on them."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


@dataclasses.dataclass
class Fig49Evidence:
    """What the Fig. 4.9 claims read.

    ``arm_runs`` (arm -> seed -> run) are the three-seed runs, with their paired VAE/GAN − VAE
    difference in the last episodes (``diff``) and over all episodes (``diff_all``), and the
    controls' differences (``controls``: ``"vae_random"`` and so on, ``None`` where not stored).
    ``grids`` are ``(name, grid, done differences, decisions)``, the grid at the plateau's
    budget first. ``drive_task`` is that grid's task readings, ``drive_diffs`` its
    differences, ``drive_names`` its arms' names and ``collapse`` its collapse table;
    ``plateau`` is the earlier grid's plateau reading and its state runs. ``decisions`` is the
    three-seed runs' length."""

    arm_runs: Mapping[str, Mapping[int, Any]]
    diff: Any
    diff_all: Any
    controls: Mapping[str, Any]
    grids: Sequence[tuple]
    drive_task: Mapping[str, Any]
    drive_diffs: Any
    drive_names: Mapping[str, str]
    collapse: Any
    plateau: tuple
    decisions: int


def record_claims(
    enc,
    sizes,
    ppo: Fig49Evidence,
    *,
    scale: str,
    evidence_scale: str,
    run_file: Mapping[str, Any],
    grid_seeds: Sequence[int],
    grid_kind: Mapping[str, str],
    enc_rows,
    enc_hist,
    grid_read,
    seed0: Mapping[str, Any],
    k1: int,
    n_test: int,
    equiv_margin: float,
    no_curve,
    dsprites_store: Path,
):
    """Record every check and claim of the page.

    ``enc`` is the page's ``carracing.Encoders`` and ``sizes`` its ``carracing/page`` setting;
    ``ppo`` holds the Fig. 4.9 runs. The grid's encoders are read from ``enc_rows`` (their
    reconstruction scores), ``enc_hist`` (their training logs) and ``grid_read`` (their probes
    and forward models), training seed 0's readings from ``seed0``. At the smoke scale no stored
    encoder or three-seed run is cited (the task check still cites the grids' stored runs,
    which every scale reads). Returns ``(checks, claims, texts, readings)``: the recorded
    checks, the recorded claims, the texts the page quotes, and the readings its summary reads
    (``carracing_claims.summary``)."""
    from thesis_rl.repro import claims, encoder_grid, experiments, settings
    from thesis_rl.repro.chapters import carracing_checks as checks
    from thesis_rl.repro.chapters import carracing_claims as cross_page
    from thesis_rl.repro.chapters import carracing_grid as grid

    alg2 = enc.alg2
    steps = (  # the three-seed PPO runs' encoders: the earlier pair
        f"one trained model each ({alg2['vae'].cfg.total_steps} VAE, "
        f"{alg2['vaegan'].cfg.total_steps} VAE/GAN updates of 100)"
    )
    stored = scale != "smoke"
    model_files = [run_file[m] for m in run_file] if stored else []
    # every claim on the codes reads the grid: one number per encoder
    pixel_on_grid = encoder_grid.complete(enc.stems_grid, ["vae_pixel"], grid_seeds)
    eg = grid.EncoderGrid(enc.stems_grid, enc_rows, grid_read, grid_kind, enc.names, stored=stored)
    enc_words = (
        f"{eg.n('vae')} trained encoders of each kind "
        f"({settings.ENCODER_STEPS:,} updates; the VAE/GAN balanced), "
        + ("every frame" if sizes.recon_stride == 1 else f"every {sizes.recon_stride}th frame")
        + f" of {len(enc.rollouts)} held-out rollouts"
    )
    # the intervals over encoders: edge fidelity, pixel error, curve probe, ...
    gr = grid.readings(eg, k1, equiv_margin, no_curve, pixel_on_grid)
    values = dict(grid.texts(eg, gr, enc_words, len(grid_seeds)))
    ppo_files = [
        r.path
        for a in ("vae", "vaegan")
        for r in ppo.arm_runs.get(a, {}).values()
        if stored and r.path
    ]
    check = dict(kind="check", scale=evidence_scale, runs=model_files)
    done = {k: v for _, _, d, _ in reversed(ppo.grids) for k, v in d.items()}
    drive, drive_done = ppo.grids[0][1], ppo.grids[0][2]
    # arm a - arm b as a Fig. 4.9 claim reads it: (estimate, files, words)
    fig49_reading = functools.partial(checks.fig49_reading, ppo.grids, steps)
    last = sizes.final_episodes

    # the checks on the codes: no speckle, and codes that beat a thumbnail
    grid_scale = "paper" if stored else scale
    check_records = grid.code_checks(
        eg, gr, enc_words, sizes.split_seeds, kind="check", scale=grid_scale
    )
    # each trained encoder against the untrained one (needs its stored runs)
    vs_random = {
        m: fig49_reading(
            m,
            "random",
            ppo.controls[f"{m}_random"],
            [
                *model_files,
                *(
                    r.path
                    for a in (m, "random")
                    for r in ppo.arm_runs[a].values()
                    if stored and r.path
                ),
            ],
        )
        for m in run_file
    }
    check_records += checks.trained_beats_random(
        vs_random, enc.names, done, last, evidence_scale, stored, kind="check"
    )
    # the discriminator check, on the grid's balanced VAE/GANs
    d_claim, quoted = checks.discriminator_check(
        enc_hist,
        [
            experiments.run_file(enc.encoder_dir, "vaegan_balanced", "paper", s)
            for s in settings.ENCODER_SEEDS
        ]
        if stored
        else [],
        **check,
    )
    check_records += [d_claim] if d_claim else []
    values.update(quoted)
    # the task check: on the grid at the plateau's budget once its state and blind arms are
    # complete, else the plateau on the earlier grid
    check_records += checks.task_checks(ppo.drive_task, ppo.plateau, drive, last, **check)
    values["drive_found_text"] = checks.drive_found_text(
        ppo.drive_diffs, drive_done, drive, ppo.drive_names, ppo.collapse, ppo.drive_task
    )
    for c in check_records:  # before the claims that rest on them
        claims.record(c)

    on_grid = ("vaegan", "vae") in done
    fig49_diff, fig49_files, fig49_words = fig49_reading(
        "vaegan", "vae", ppo.diff, model_files + ppo_files
    )
    if not on_grid:
        fig49_words += f", {ppo.decisions:,} decisions per run"
    words = {
        "enc_words": enc_words,
        "steps": steps,
        "n_r": len(enc.rollouts),
        "split_seeds": sizes.split_seeds,
        "n_test": n_test,
        "equiv_margin": equiv_margin,
    }
    fig49 = {
        "diff": fig49_diff,
        "diff_all": ppo.diff_all,
        "words": fig49_words,
        "files": fig49_files,
        "stored": stored,
        "on_grid": on_grid,
        "scale": "paper" if on_grid else evidence_scale,
    }
    records = grid.code_claims(eg, gr, seed0, words, grid_scale)
    records.append(checks.fig49_claim(fig49, drive_done, last))
    for c in records:
        claims.record(c)

    # §4.4: the dSprites metric scores of the stored models, read as the dSprites page reads
    # them (one run file per metric seed, thesis-rl run dsprites_metrics)
    metric_runs, metric_scores, ds_vaegan = cross_page.dsprites_scores(
        dsprites_store.parent / "dsprites_metrics"
    )
    cross, higgins_diff, mismatch = cross_page.cross_page_claim(
        metric_runs,
        metric_scores,
        ds_vaegan,
        fig49,
        last,
        (
            "ch4.check.trained_beats_random.vae",
            "ch4.check.trained_beats_random.vaegan",
            *checks.TASK_CHECKS,
        ),
    )
    claims.record(cross)
    records.append(cross)
    readings = {
        "higgins_diff": higgins_diff,
        "mismatch": mismatch,
        "fig49_diff": fig49_diff,
        "fig49_words": fig49_words,
        "on_grid": on_grid,
    }
    return check_records, records, values, readings
