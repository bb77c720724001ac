"""Chapter 4.2's claims on the codes read the grid's encoders, one number per trained encoder
(``book/04b_carracing.md``, "Every encoder of the grid, read alike"): :class:`EncoderGrid` holds
what the page measured of each, :func:`readings` the intervals over encoders, :func:`texts` the
sentences that quote them, and :func:`code_checks` the validity checks the claims rest on (no
speckle, codes that beat a thumbnail)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np


@dataclasses.dataclass
class EncoderGrid:
    """The grid's encoders as the page measured them: ``stems`` (``kind -> seed -> stem``),
    ``rows`` (``(kind, seed) ->`` the reconstruction measures of the table of the grid's
    encoders), ``reads`` (``(kind, seed) ->`` the probes' and the forward model's readings),
    ``kinds`` (page model -> the grid's kind), ``names`` (page model -> its name) and
    ``stored`` (whether the encoders are stored runs that a claim cites, not trained here)."""

    stems: Mapping[str, Mapping[int, Any]]
    rows: Mapping[tuple[str, int], Mapping[str, Any]]
    reads: Mapping[tuple[str, int], Mapping[str, Any]]
    kinds: Mapping[str, str]
    names: Mapping[str, str]
    stored: bool = True

    @staticmethod
    def over(table, kind: str, col: str) -> np.ndarray:
        """One value of ``col`` per stored encoder of ``kind`` in ``table``, in seed order."""
        return np.array([row[col] for (k, _), row in sorted(table.items()) if k == kind])

    def values(self, m: str, col: str) -> np.ndarray:
        """The reconstruction measure ``col`` for every encoder of page model ``m``."""
        return self.over(self.rows, self.kinds[m], col)

    def read(self, m: str, col: str) -> np.ndarray:
        """The reading ``col`` for every encoder of page model ``m``."""
        return self.over(self.reads, self.kinds[m], col)

    def n(self, m: str) -> int:
        """How many encoders of page model ``m`` are stored."""
        return len(self.stems[self.kinds[m]])

    def files(self, *kinds: str) -> list[str]:
        """The run files of the grid's encoders of ``kinds`` (none where not ``stored``)."""
        if not self.stored:
            return []
        return [f"{self.stems[k][s]}.json.gz" for k in kinds for s in self.stems[k]]


def readings(eg: EncoderGrid, k1: int, equiv_margin: float, no_curve, pixel_on_grid: bool):
    """The intervals over encoders the claims on the codes read: the speckle margin per model
    (log of ``balance.SPECKLE_LIMIT`` over its speckle ratio, t), edge fidelity VAE/GAN − VAE
    and − pixel VAE (Welch t; ``None`` where that VAE is not on the grid), the equivalence margin
    of their pixel errors (from Welch t on the logs, ``equiv_margin``), the curve probe's
    VAE/GAN − VAE, each model's margin over the thumbnail, and 1 − the forward model's error
    over copy-last's at ``k1`` steps. ``no_curve`` stands in where a smoke run's rollouts hold
    one class only."""
    from thesis_rl.core import stats
    from thesis_rl.repro import balance, encoder_grid

    def measured(interval, *values):
        finite = np.isfinite(np.concatenate(values)).all()
        return interval(*values) if finite else no_curve

    many = [m for m in eg.names if eg.n(m) > 1]  # an interval needs two
    log_mse = {m: np.log(eg.values(m, "MSE ÷ mean frame's")) for m in eg.names}
    curve = {m: eg.read(m, "curve, 10-NN") for m in eg.names}
    d_log = stats.welch_t_diff(log_mse["vaegan"], log_mse["vae"])
    return {
        "many": many,
        "log_mse": log_mse,
        "speckle": {
            m: stats.t_interval(np.log(balance.SPECKLE_LIMIT / eg.values(m, "speckle ×")))
            for m in many
        },
        "edge": stats.welch_t_diff(
            eg.values("vaegan", "edge fidelity"), eg.values("vae", "edge fidelity")
        ),
        "edge_pixel": stats.welch_t_diff(
            eg.values("vaegan", "edge fidelity"), eg.values("vae_pixel", "edge fidelity")
        )
        if pixel_on_grid
        else None,
        "equiv": encoder_grid.equivalence_margin(d_log, equiv_margin),
        "d_log": d_log,
        "curve": measured(stats.welch_t_diff, curve["vaegan"], curve["vae"]),
        "curve_pixel": measured(stats.welch_t_diff, curve["vaegan"], curve["vae_pixel"])
        if pixel_on_grid
        else None,
        "thumb": {m: measured(stats.t_interval, eg.read(m, "over thumbnail")) for m in many},
        "forward": stats.t_interval(1 - eg.read("vaegan", f"forward ÷ copy, k={k1}")),
    }


def _holds_zero(e) -> bool:
    return e.low <= 0 <= e.high


def texts(eg: EncoderGrid, r: Mapping[str, Any], enc_words: str, n_seeds: int) -> dict[str, str]:
    """The sentences of "What we found" that quote :func:`readings` ``r``: the pixel-error
    ratio, each interval in words, the codes' KL per encoder, edge fidelity against the
    pixel-weighted VAE (or why it is not read yet, of ``n_seeds`` encoders), and what the
    sharpness readings say together."""
    from thesis_rl.repro import report

    itxt = report.interval_text
    d_log, edge, edge_pixel = r["d_log"], r["edge"], r["edge_pixel"]
    pixel_on_grid = edge_pixel is not None
    out = {
        "mse_ratio_grid_text": f"{np.exp(d_log.value):.2f} "
        f"[{np.exp(d_log.low):.2f}, {np.exp(d_log.high):.2f}]"
    }
    quoted = {
        "equiv_grid": r["equiv"],
        "edge_grid": edge,
        "curve_grid": r["curve"],
        "forward_grid": r["forward"],
        **{f"thumb_grid_{m}": e for m, e in r["thumb"].items()},
    }
    for key, e in quoted.items():
        out[f"{key}_text"] = itxt(e, ".3f" if "forward" not in key else ".2f")
    out["kl_grid_text"] = ", ".join(
        f"{eg.names[m]} " + "/".join(f"{x:.0f}" for x in eg.values(m, "KL (nats)"))
        for m in eg.names
    )
    n_pixel = eg.n("vae_pixel") if "vae_pixel" in eg.names else 0
    out["edge_pixel_grid_text"] = (
        f"VAE/GAN − pixel VAE {itxt(edge_pixel, '.3f')}, against VAE/GAN − VAE {itxt(edge, '.3f')}"
        if pixel_on_grid
        else f"VAE/GAN − VAE {itxt(edge, '.3f')}; the pixel-weighted VAE, "
        "the control that separates the adversary from the weak KL "
        f"pressure, has {n_pixel} of "
        f"{n_seeds} encoders stored, so the verdict reads the plain "
        "VAE for now"
    )
    log_mse = r["log_mse"]
    pixel_mse = (
        np.exp(np.mean(log_mse["vae_pixel"]) - np.mean(log_mse["vae"])) if pixel_on_grid else None
    )
    out["steeper_text"] = (
        "Its edges are the steeper ones too; why is what the control answers."
        if edge.low > 0
        else "Its edges are the flatter ones."
        if edge.high < 0
        else "Their edges are alike."
    )
    out["sharp_mechanism_text"] = (
        ""
        if not pixel_on_grid
        else (
            "So the edges come from the loss weights, not the adversary: the "
            "pixel-weighted VAE, with no discriminator at all, is as sharp as the "
            "VAE/GAN to within the interval, and its pixel error is "
            f"{pixel_mse:.2f} times the VAE's too (geometric mean over encoders)."
            if _holds_zero(edge_pixel) and edge.low > 0
            else "The adversary adds sharpness beyond what the weights give: the "
            "VAE/GAN's edges are steeper than the pixel-weighted VAE's."
            if edge_pixel.low > 0
            else "The pixel-weighted VAE's edges are the steeper ones: the adversary "
            "takes sharpness away."
            if edge_pixel.high < 0
            else ""
        )
    )
    out["sharp_grid_text"] = (
        f"Over the grid's encoders ({enc_words}), VAE/GAN − VAE is "
        f"{itxt(edge, '.3f')} (Welch t over encoders)"
        + (f", VAE/GAN − pixel VAE {itxt(edge_pixel, '.3f')}" if pixel_on_grid else "")
        + ", and the speckle ratios are "
        + ", ".join(
            f"{eg.names[m]} " + "/".join(f"{x:.2f}" for x in eg.values(m, "speckle ×"))
            for m in eg.names
        )
        + " (one per encoder)."
    )
    return out


def code_checks(eg: EncoderGrid, r: Mapping[str, Any], enc_words: str, split_seeds: int, **check):
    """The validity checks on the codes, per page model with at least two encoders: its
    reconstructions carry no more speckle than twice the frames' own, and its codes read the
    curve ahead better than an 8 × 8 × 3 thumbnail; ``check`` holds their ``kind`` and
    ``scale``."""
    from thesis_rl.repro import claims

    speckle = [
        claims.Claim(
            id=f"ch4.check.no_speckle.{m}",
            source="§4.3.1, Fig. 4.4 (a validity check, ours)",
            statement=(
                f"the {eg.names[m]}'s reconstructions carry no more speckle than "
                "twice the originals' own"
            ),
            measure=(
                "log(2 / speckle ratio): the 3 x 3 median filter's residual "
                "energy of reconstructions over that of the held-out frames "
                "(image_quality.speckle), t over the encoders' ratios; "
                f"{enc_words}; > 0 passes"
            ),
            ours=r["speckle"][m],
            section="fig-4-4-reconstructions",
            runs=eg.files(eg.kinds[m]),
            **check,
        )
        for m in r["many"]
    ]
    thumbnail = [
        claims.Claim(
            id=f"ch4.check.codes_beat_thumbnail.{m}",
            source="§4.3.1, Figs. 4.5-4.6 (a validity check, ours)",
            statement=(
                f"the trained {eg.names[m]} codes beat a thumbnail (curve ahead vs straight)"
            ),
            measure=(
                "balanced accuracy of a probe of curve-ahead vs straight, "
                f"{eg.names[m]} codes minus the 8 x 8 x 3 pixel thumbnail, the "
                "smaller of the 10-NN and the linear probe's margins, each "
                f"the mean over {split_seeds} 70/30 splits of the "
                f"held-out rollouts; t over the {eg.n(m)} encoders; > 0 passes"
            ),
            ours=r["thumb"][m],
            section="ch4-grid-readings",
            runs=eg.files(eg.kinds[m]),
            note="the interval covers retraining the encoder; the splits are "
            "the same for every code",
            **check,
        )
        for m in r["many"]
    ]
    return speckle + thumbnail


def code_claims(
    eg: EncoderGrid,
    gr: Mapping[str, Any],
    seed0: Mapping[str, Any],
    words: Mapping[str, Any],
    scale: str,
) -> list:
    """The page's four claims on the codes, each reading the grid's encoders (:func:`readings`
    ``gr``) with training seed 0's reading beside it (``seed0``: ``equiv``, ``edge``,
    ``edge_pixel``, ``edge_alg2``, ``sharp``, ``curve``, ``map`` and ``forward``, the forward
    model's error over copy-last's): Fig. 4.4's equal reconstructions, §4.3.1's sharpness
    through the adversary (against the pixel-weighted VAE where every seed of it is stored),
    Figs. 4.5-4.6's clusters and Fig. 5.5's forward model. ``words`` holds the measures' words:
    ``enc_words``, ``steps`` (the earlier pair), ``n_r`` (held-out rollouts), ``split_seeds``,
    ``n_test`` (test rollouts) and ``equiv_margin``."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims

    enc_words, steps, n_r = words["enc_words"], words["steps"], words["n_r"]
    split_seeds, n_test = words["split_seeds"], words["n_test"]
    equiv_margin = words["equiv_margin"]
    pixel_on_grid = gr["edge_pixel"] is not None
    return [
        claims.Claim(
            id="ch4.fig4_4.equal_reconstruction",
            source="§4.3.1, Fig. 4.4",
            kind="shape",
            statement="Both VAE and VAE/GAN reconstruct images equally well",
            measure=(
                f"equivalence margin: {equiv_margin} minus |pixel MSE of "
                "VAE/GAN / pixel MSE of VAE − 1| on held-out frames, the "
                "ratio's interval from Welch t on the encoders' log MSE; "
                f"{enc_words}"
            ),
            ours=gr["equiv"],
            scale=scale,
            runs=eg.files("vae", "vaegan_balanced"),
            section="fig-4-4-reconstructions",
            other_readings=(
                claims.Reading(
                    name="training seed 0 of each kind",
                    ours=seed0["equiv"],
                    measure="the same margin, 95 % CI over held-out rollouts",
                ),
            ),
            note=(
                f"positive: the two pixel errors lie within {equiv_margin:.0%} "
                "of each other (margin ours)"
            ),
        ),
        claims.Claim(
            id="ch4.s4_3_1.adversarial_sharper",
            source="§4.3.1 (citing Goodfellow 2017)",
            kind="ordering",
            statement="the adversarial loss provides sharp reconstruction",
            measure=(
                "edge fidelity (image_quality.edge_fidelity: the "
                "reconstruction's gradient along the original's at its "
                "strongest 10 % of edges, over the original's), VAE/GAN minus "
                + (
                    "the pixel-weighted VAE (the same loss weights, no adversary)"
                    if pixel_on_grid
                    else "VAE (the pixel-weighted VAE, the control of the one "
                    "factor, is not stored for every seed)"
                )
                + f", Welch t over encoders; {enc_words}"
            ),
            ours=gr["edge_pixel"] if pixel_on_grid else gr["edge"],
            scale=scale,
            runs=eg.files("vaegan_balanced", "vae_pixel" if pixel_on_grid else "vae"),
            section="fig-4-4-reconstructions",
            checks=(
                "ch4.check.no_speckle.vaegan",
                *(("ch4.check.no_speckle.vae_pixel",) if pixel_on_grid else ()),
                "ch4.check.discriminator_plays",
            ),
            other_readings=(
                *(
                    (
                        claims.Reading(
                            name="against the plain VAE",
                            ours=gr["edge"],
                            measure="edge fidelity, VAE/GAN minus VAE, Welch t over encoders",
                        ),
                    )
                    if pixel_on_grid
                    else ()
                ),
                claims.Reading(
                    name="training seed 0 of each kind",
                    ours=seed0["edge_pixel"] if pixel_on_grid else seed0["edge"],
                    measure=f"the same difference, paired over {n_r} held-out rollouts",
                ),
                claims.Reading(
                    name="the earlier pair (the VAE/GAN of Algorithm 2, "
                    "Larsen et al.'s pausing rule)",
                    ours=seed0["edge_alg2"],
                    measure=(
                        "edge fidelity, VAE/GAN minus VAE, paired over "
                        f"{n_r} held-out rollouts; {steps}"
                    ),
                ),
                claims.Reading(
                    name="Laplacian variance (noise raises it too)",
                    ours=seed0["sharp"],
                    measure=(
                        "Laplacian variance of reconstructions over the "
                        "originals', VAE/GAN minus VAE, training seed 0"
                    ),
                ),
            ),
            note=(
                "read on the edges: per-pixel speckle raises the Laplacian "
                "variance as much as sharp edges do"
            ),
        ),
        claims.Claim(
            id="ch4.fig4_5.vaegan_clusters",
            source="§4.3.1, Figs. 4.5-4.6",
            kind="ordering",
            statement=(
                "The VAE/GAN's result shows some clear clusters, such as "
                "corner "
                "images at the bottom left cluster or straight courses at the "
                "upper left part in the biggest cluster"
            ),
            measure=(
                "balanced accuracy of a 10-NN probe of curve-ahead vs straight "
                "from the codes (the mean over "
                f"{split_seeds} 70/30 splits of the held-out rollouts), "
                f"VAE/GAN minus VAE, Welch t over encoders; {enc_words}"
            ),
            ours=gr["curve"],
            scale=scale,
            runs=eg.files("vae", "vaegan_balanced"),
            section="ch4-grid-readings",
            other_readings=(
                *(
                    (
                        claims.Reading(
                            name="against the pixel-weighted VAE",
                            ours=gr["curve_pixel"],
                            measure="the same probe, VAE/GAN minus pixel VAE",
                        ),
                    )
                    if pixel_on_grid
                    else ()
                ),
                claims.Reading(
                    name="training seed 0 of each kind",
                    ours=seed0["curve"],
                    measure=f"paired over {split_seeds} splits",
                ),
                *(
                    ()
                    if seed0["map"] is None
                    else (
                        claims.Reading(
                            name="in the 2-d t-SNE maps, training seed 0",
                            ours=seed0["map"],
                            measure=(
                                "10-NN balanced accuracy of curve vs straight from "
                                "t-SNE map position, VAE/GAN minus VAE"
                            ),
                        ),
                    )
                ),
            ),
            note="the interval covers retraining the encoder",
            checks=tuple(f"ch4.check.codes_beat_thumbnail.{m}" for m in ("vae", "vaegan")),
        ),
        claims.Claim(
            id="ch5.fig5_5.forward_model_predicts",
            source="§5.2, Fig. 5.5",
            kind="ordering",
            statement="the forward prediction model predicts the next "
            "observation's latent vector well",
            measure=(
                "1 − (one-step MSE of the GRU forward model / copy-last's) "
                "on VAE/GAN codes of held-out test rollouts "
                f"({n_test} rollouts), t over the "
                f"{eg.n('vaegan')} balanced VAE/GAN encoders"
            ),
            ours=gr["forward"],
            scale=scale,
            runs=eg.files("vaegan_balanced"),
            section="ch4-grid-readings",
            other_readings=(
                claims.Reading(
                    name="training seed 0, over test rollouts",
                    ours=stats.Estimate(
                        1 - seed0["forward"].value,
                        1 - seed0["forward"].high,
                        1 - seed0["forward"].low,
                        seed0["forward"].n,
                    ),
                    measure="the same, 95 % CI over test rollouts",
                ),
            ),
            note="positive: better than copying the last code",
        ),
    ]
