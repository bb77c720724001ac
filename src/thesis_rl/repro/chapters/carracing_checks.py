"""Chapter 4.2's validity checks on the learner and the VAE/GAN (``book/04b_carracing.md``): how a
Fig. 4.9 difference is read (:func:`fig49_reading`: the first grid whose arms are complete, else
the three-seed runs), each trained encoder against the untrained one
(:func:`trained_beats_random`), the balanced discriminator in the game
(:func:`discriminator_check`), the task checks (:func:`task_checks`) and what the grid at the
plateau's budget has found so far (:func:`drive_found_text`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

TASK_CHECKS = ("ch4.check.state_plateau", "ch4.check.state_beats_blind")
"""the task checks every Fig. 4.9 verdict rests on"""


def fig49_reading(grids: Sequence[tuple], steps: str, a: str, b: str, three_seed, three_seed_files):
    """Arm ``a`` minus arm ``b`` as a Fig. 4.9 claim reads it: ``(estimate, run files, the
    measure's words)``. The first of ``grids`` (``(name, grid, done differences, decisions)``)
    whose two arms are complete gives its t over encoder means; else the three-seed runs'
    paired t (``three_seed``, on ``three_seed_files``; ``steps`` names their encoders)."""
    from thesis_rl.repro import fig49_grid

    for name, g, done, decisions in grids:
        if (a, b) in done:
            files = fig49_grid.run_files(g, [a, b])
            n_runs = len(g[a]) + len(g[b])
            n_enc = sum("ch4_encoders/" in str(f) for f in files)
            return (
                done[a, b],
                files,
                (
                    f"{name}: Welch t over encoder-level means ({n_runs} runs, "
                    f"{n_enc} trained encoders), {decisions:,} decisions per "
                    "run, every arm's codes standardised alike"
                ),
            )
    return (
        three_seed,
        three_seed_files,
        (
            f"paired over {three_seed.n if three_seed else 0} seeds "
            f"(same tracks per seed, t), {steps}"
        ),
    )


def trained_beats_random(
    readings: Mapping[str, tuple],
    names: Mapping[str, str],
    done,
    last: int,
    scale: str,
    stored: bool,
    **check,
) -> list:
    """The checks "the trained encoder beats the untrained one", per page model of ``readings``
    (``model -> fig49_reading(model, "random", ...)``; one whose estimate is ``None`` is not
    run). ``done`` holds the grids' complete differences, ``scale`` the three-seed runs'
    scale, ``stored`` whether the runs are cited; ``check`` the claims' ``kind``."""
    from thesis_rl.repro import claims

    out = []
    for m, (e, files, words) in readings.items():
        if e is None:
            continue
        on_grid = (m, "random") in done
        out.append(
            claims.Claim(
                id=f"ch4.check.trained_beats_random.{m}",
                source="§4.3.2, Fig. 4.9 (a validity check, ours)",
                statement=f"the trained {names[m]} encoder beats the untrained one",
                measure=(
                    f"mean return of the last {last} training "
                    f"episodes, PPO on {names[m]} codes minus PPO on untrained-"
                    f"encoder codes, {words}; > 0 passes"
                ),
                ours=e,
                section="ch4-carracing-ppo",
                note="every arm's codes standardised alike"
                if on_grid
                else ("the untrained encoder's codes are standardised, the trained ones fed raw"),
                **{
                    **check,
                    "runs": files if stored else [],
                    "scale": "paper" if on_grid else scale,
                },
            )
        )
    return out


def discriminator_check(enc_hist: Mapping[tuple[str, int], Any], files: Sequence[Any], **check):
    """The balanced VAE/GANs' discriminators in the game (``balance.discriminator_check`` on each
    history of ``enc_hist``, keyed ``(kind, seed)``): the claim (``None`` where none is stored),
    on the run ``files``, and the sentences the page quotes of it. Returns ``(claim, values)``."""
    from thesis_rl.core import stats
    from thesis_rl.repro import balance, claims

    d_checks = [
        balance.discriminator_check(h)
        for (k, _), h in sorted(enc_hist.items())
        if k == "vaegan_balanced"
    ]
    shares_recorded = all(c["share_recorded"] for c in d_checks)
    claim = None
    if d_checks:
        claim = claims.Claim(
            id="ch4.check.discriminator_plays",
            source="§4.3.1, Algorithm 2 (a validity check, ours)",
            statement=(
                "the balanced VAE/GAN's discriminator is in the game: better "
                "than chance, not always right"
            ),
            measure=(
                "distance of its balanced accuracy (real frames against "
                "reconstructed and sampled ones, each step's fresh batch, "
                f"before the step) over the last {balance.LATE:.0%} of "
                f"training to the nearer edge of {list(balance.D_BAND)}, "
                f"t over {len(d_checks)} encoders; > 0 passes"
            ),
            ours=stats.t_interval(np.array([c["margin"] for c in d_checks])),
            section="the-encoders-of-the-grid-seed-by-seed",
            note="the share of the decoder's gradient that comes through "
            f"the discriminator must reach {balance.SHARE_FLOOR:.0%} too, "
            + (
                "and is recorded by every run"
                if shares_recorded
                else "but these runs did not record it, so that half of the check is not made"
            ),
            **{**check, "scale": "paper", "runs": list(files)},
        )
    values = {
        "d_check_text": "; ".join(
            f"seed {i}: balanced accuracy {c['balanced']:.2f} (real "
            f"{c['acc_real']:.2f}, reconstructed {c['acc_rec']:.2f}, sampled "
            f"{c['acc_gen']:.2f})"
            + (f", {c['grad_share']:.0%} of the decoder's gradient" if c["share_recorded"] else "")
            + f", {c['reason']}"
            for i, c in enumerate(d_checks)
        )
        or "no balanced VAE/GAN of the grid is stored",
        "d_share_floor": f"{balance.SHARE_FLOOR:.0%}",
        "d_share_text": (
            "Every run records it, and it is part of the check."
            if d_checks and shares_recorded
            else "The runs stored here were trained before it was logged, so that "
            "half of the check is not made on them; runs trained since log it."
        ),
    }
    return claim, values


def task_checks(drive_task: Mapping[str, Any], earlier, drive, last: int, **check) -> list:
    """The task checks (:data:`TASK_CHECKS`): the state arm's plateau, on the grid at the
    plateau's budget once its state arm is complete (``drive_task``,
    ``task_check.drive_checks``), else on the earlier grid (``earlier``: its plateau margin and
    state runs); and the driving state against the blind agent, where both arms of ``drive``
    are complete."""
    from thesis_rl.repro import claims, fig49_grid, settings, task_check

    on_drive = drive_task["plateau"] is not None
    plateau, runs, decisions, section = (
        (
            drive_task["plateau"],
            drive_task["state_runs"],
            settings.DRIVE_DECISIONS,
            "ch4-carracing-drive",
        )
        if on_drive
        else (*earlier, settings.FIG49_DECISIONS, "ch4-carracing-task")
    )
    out = []
    if plateau is not None:
        out.append(
            claims.Claim(
                id="ch4.check.state_plateau",
                source="§4.3.2, Fig. 4.9 (a validity check, ours)",
                statement=(
                    "the ground-truth state arm has reached its plateau at the grid's budget"
                ),
                measure=(
                    f"{task_check.PLATEAU_RISE:.0%} minus the rise of the fitted "
                    "line through its episode returns over the last tenth of "
                    "training, relative to its level (task_check.relative_rise), "
                    f"t over its {len(runs)} runs of "
                    f"{decisions:,} decisions; > 0 passes"
                ),
                ours=plateau,
                section=section,
                note="on the grid at the plateau's budget, the driving state"
                if on_drive
                else "on the earlier grid, which has no blind agent",
                **{**check, "scale": "paper", "runs": [r.path for r in runs]},
            )
        )
    if drive_task["beats_blind"] is not None:
        out.append(
            claims.Claim(
                id="ch4.check.state_beats_blind",
                source="§4.3.2, Fig. 4.9 (a validity check, ours)",
                statement="the ground-truth state arm clearly beats a blind agent",
                measure=(
                    f"mean return of the last {last} training "
                    "episodes, the driving state minus the blind agent (the same "
                    "PPO on a constant input), Welch t over their "
                    f"{len(drive['state'])} and {len(drive['blind'])} runs of "
                    f"{settings.DRIVE_DECISIONS:,} decisions; > 0 passes"
                ),
                ours=drive_task["beats_blind"],
                section="ch4-carracing-drive",
                **{
                    **check,
                    "scale": "paper",
                    "runs": fig49_grid.run_files(drive, ["state", "blind"]),
                },
            )
        )
    return out


def drive_found_text(
    drive_diffs, drive_done, drive, names: Mapping[str, str], collapse, drive_task=None
) -> str:
    """What the grid at the plateau's budget has found so far: VAE/GAN − VAE once both arms are
    complete, else how far it is; its task check (``drive_task``,
    ``fig49_grid.task_readings``) once either half is made; and its collapses
    (``fig49_grid.collapse_rows``), if any."""
    from thesis_rl.repro import fig49_grid, settings

    vs = drive_diffs.loc["VAE/GAN − VAE"]
    grid = (
        "the grid at the plateau's budget, which has the blind agent and "
        "runs to where the budget runs put the driving state's plateau,"
    )
    found = (
        f"On {grid} VAE/GAN − VAE is {vs[fig49_grid.INTERVALS['t_encoders']]} (t over encoders). "
        if ("vaegan", "vae") in drive_done
        else f"T{grid[1:]} is still being run, "
        f"with {fig49_grid.status_text(drive, settings.DRIVE_SEEDS, names)}; "
        "no verdict is drawn from it until its arms are complete. "
    )
    if drive_task and (drive_task["beats_blind"] is not None or drive_task["plateau"] is not None):
        found += (
            "Its task check is made already. "
            + fig49_grid.task_text(drive_task, drive, settings.DRIVE_SEEDS)
            + " "
        )
    collapsed = len(collapse) and collapse["collapsed"].str[0].ne("0").any()
    return found + (
        "Under Table 4.1's constant learning rate a long run can also "
        "collapse. " + fig49_grid.collapse_text(collapse) + " "
        if collapsed
        else ""
    )


def fig49_claim(fig49: Mapping[str, Any], drive_done, last: int):
    """§4.3.2's Fig. 4.9 claim, VAE/GAN over VAE in the mean return of the last ``last``
    episodes, as :func:`fig49_reading` read it; ``fig49`` holds its ``diff``, ``diff_all``
    (all episodes, the three-seed runs'), ``words``, ``files``, ``stored``, ``scale`` and
    ``on_grid``. Against the pixel-weighted VAE too, where the grid at the plateau's budget
    (``drive_done``) has both arms; it rests on the untrained-encoder and task checks."""
    from thesis_rl.repro import claims

    on_grid = fig49["on_grid"]
    return claims.Claim(
        id="ch4.fig4_9.vaegan_beats_vae",
        source="§4.3.2, Fig. 4.9",
        kind="ordering",
        statement=(
            "the RL agent learns its policy using VAE/GAN encoding "
            "outperforms the one with VAE encoding"
        ),
        measure=(
            f"mean return of the last {last} training "
            f"episodes, PPO on VAE/GAN codes minus PPO on VAE codes, "
            f"{fig49['words']}"
        ),
        ours=fig49["diff"],
        scale=fig49["scale"],
        runs=fig49["files"] if fig49["stored"] else [],
        section="ch4-carracing-ppo",
        other_readings=(
            *(
                (
                    claims.Reading(
                        name="against the pixel-weighted VAE",
                        ours=drive_done["vaegan", "vae_pixel"],
                        measure="the same return, VAE/GAN minus the pixel-weighted "
                        "VAE (the same loss weights, no adversary), Welch t over "
                        "encoders, the grid at the plateau's budget",
                    ),
                )
                if ("vaegan", "vae_pixel") in drive_done
                else ()
            ),
            claims.Reading(
                name="over all episodes (area under the curve)"
                + (", the three-seed runs" if on_grid else ""),
                ours=fig49["diff_all"],
                measure="mean return of all training episodes, VAE/GAN minus VAE",
            ),
        ),
        checks=(
            "ch4.check.trained_beats_random.vae",
            "ch4.check.trained_beats_random.vaegan",
            *TASK_CHECKS,
        ),
        note=(
            "the interval covers retrained encoders as well as PPO seeds"
            if on_grid
            else "the thesis also averages three seeds; the interval covers "
            "seeds, not retrained models (one encoder of each kind)"
        ),
    )


def task_values(grid_state: Sequence[Any], budget: Mapping[str, Any]):
    """The task check on the earlier grid and the budget runs (``thesis-rl run ch4_budget``):
    the state arm's plateau margin (``None`` where not measured), and the sentences the page
    quotes: the margin, each run's rise over its last tenth, what the budget runs show, and
    whether the Beta policy learns from the driving state. Returns ``(margin, values)``."""
    from thesis_rl.repro import report, task_check

    def last_mean(run, n=100):  # a run's mean return over its last n episodes
        return float(np.mean(np.asarray(run.table["return"], float)[-n:]))

    plateau = task_check.plateau_margin(grid_state)
    rises = [task_check.relative_rise(r) for r in grid_state]
    values = {
        "plateau_text": report.interval_text(plateau, ".2f")
        if plateau is not None
        else "not measured",
        "state_rises": ", ".join(f"{x:+.0%}" for x in rises),
        "budget_text": task_check.budget_text(budget),
        "beta_text": (
            "The Beta policy, then, can learn the task: from the driving state it "
            f"ends at {last_mean(budget['state_driving_beta']):.0f} (the Gaussian "
            f"policy at {last_mean(budget['state_driving']):.0f}). Where it stays "
            "near zero, on the stored grid's codes at 100,000 decisions, it is "
            "the codes or the budget that fall short, not the policy."
            if {"state_driving", "state_driving_beta"} <= set(budget)
            else ""
        ),
    }
    return plateau, values


def drive_values(drive, budget: Mapping[str, Any], names: Mapping[str, str]) -> dict[str, str]:
    """The grid at the plateau's budget in words: its budget (from the driving state's plateau
    in the budget runs), its decisions, how much of it is stored and its cost."""
    from thesis_rl.repro import fig49_grid, settings, task_check

    level = (
        task_check.plateau_decisions(budget["state_driving"]) if "state_driving" in budget else None
    )
    return {
        "drive_budget_text": (
            f"{settings.DRIVE_DECISIONS:,} decisions a run: the driving state "
            f"levels off at about {level:,} decisions, and half as much again "
            "leaves room for the pixel arms, which see the road only through a "
            "code"
            if level
            else f"{settings.DRIVE_DECISIONS:,} decisions a run (the budget runs "
            "that would place it are not stored)"
        ),
        "drive_decisions": f"{settings.DRIVE_DECISIONS:,}",
        "drive_status": fig49_grid.status_text(drive, settings.DRIVE_SEEDS, names),
        "drive_cpu_hours": f"{settings.DRIVE_CPU_HOURS:.0f}",
    }
