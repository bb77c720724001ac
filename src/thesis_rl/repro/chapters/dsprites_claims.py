"""Chapter 4.1's claims and findings (``book/04a_dsprites.md``): the known result the rankings
rest on (:func:`known_result`), the numbers and sentences of "What we found"
(:func:`findings_values`, :func:`answer_values`) and the claims of Fig. 4.11 and §4.3.2
(:func:`fig411_claims`), from the scores and comparisons that
:mod:`thesis_rl.repro.chapters.dsprites` reads."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from thesis_rl.repro.chapters.dsprites import (
    BETA,
    LONGER,
    PIXEL_READING,
    PLAIN,
    paired,
    ranking,
    values,
)


@dataclass
class Comparison:
    """What the page compares: the metric scores and classifier curves with the models' names,
    the VAE and the ranked VAE/GAN (and the β-VAE, and Algorithm 2 as printed), the paired
    VAE − VAE/GAN per metric (``diffs``), against the other readings (``reading_diffs``), and
    VAE/GAN − VAE in the classifier's final cross-entropy (``ce_diff``)."""

    scores: Any
    curves: Any
    vae: str
    bvae: str
    vaegan: str
    alg2: str
    diffs: Mapping[str, Any]
    reading_diffs: Mapping[str, Any]
    ce_diff: Any
    other: Sequence[str] = field(default_factory=tuple)

    @property
    def verdicts(self) -> dict[str, str]:
        """metric -> what VAE − VAE/GAN says (``dsprites.ranking``)"""
        return {k: ranking(e) for k, e in self.diffs.items()}

    @property
    def disagree(self) -> list[str]:
        """the other metrics that rank the pair significantly opposite to Higgins'"""
        v = self.verdicts
        opposite = {"VAE better", "VAE/GAN better"}
        return [k for k in v if k != "Higgins (acc.)" and {v[k], v["Higgins (acc.)"]} == opposite]


def mean_accuracy(frame, rep: str) -> float:
    """``rep``'s mean Higgins accuracy over metric seeds."""
    return float(frame.loc[frame.representation == rep, "higgins_accuracy"].mean())


def _reading_words(c: Comparison, name: str) -> str:
    said = {
        k.split(",")[0]: ranking(e) for k, e in c.reading_diffs.items() if k.endswith(f"vs {name}")
    }
    words = "; ".join(f"{k}: {v.replace('VAE/GAN', name)}" for k, v in said.items())
    return words + (
        " (not all four give the same ranking)"
        if len(set(said.values())) > 1
        else " (all four give the same ranking)"
    )


def findings_values(c: Comparison, ranked: str, n_seeds: int, prev):
    """The numbers and sentences "What we found" quotes: the final cross-entropy difference,
    the Higgins accuracies, what Higgins says, which VAE/GAN is ranked, how many metrics
    disagree, the other readings in words, and the first models' verdict beside the stored
    models' (``prev``: their scores, empty at smoke scale)."""
    from thesis_rl.core import stats
    from thesis_rl.repro import report

    out: dict[str, Any] = dict(report.estimate_fields("ce_diff", c.ce_diff))
    reps = {"acc_vae": c.vae, "acc_vaegan": c.vaegan, "acc_bvae": c.bvae, "acc_gt": "ground truth"}
    out |= {key: mean_accuracy(c.scores, rep) for key, rep in reps.items()}
    verdicts = c.verdicts
    out["higgins_says"] = verdicts["Higgins (acc.)"]
    out["ranked_vaegan"] = (
        "the balanced one, whose discriminator plays (above)"
        if ranked == "vaegan_balanced"
        else "Algorithm 2 as printed (no balanced model is stored)"
    )
    out["n_disagree"] = len(c.disagree)
    out["agree_text"] = (
        "all four metrics give the same ranking"
        if len(set(verdicts.values())) == 1
        else "the four metrics do not all give the same ranking: "
        + "; ".join(f"{k}: {v}" for k, v in verdicts.items())
    )
    out["n_seeds"] = int(n_seeds)
    out["pixel_text"] = (
        "not measured on the stored models (that reading was not retrained; "
        "its scores on the first models are in the comparison table above)"
        if PIXEL_READING not in c.other
        else _reading_words(c, PIXEL_READING)
    )
    out["printed_text"] = (
        "Algorithm 2 as printed is the VAE/GAN ranked here: no balanced model is stored yet"
        if c.alg2 not in c.other
        else "Against Algorithm 2 as printed, whose discriminator barely "
        "steps, the VAE comes out as: " + _reading_words(c, c.alg2)
    )
    if len(prev):
        prev_acc = prev.pivot(index="seed", columns="representation", values="higgins_accuracy")
        # the first models had no balanced VAE/GAN
        prev_says = ranking(
            stats.ci_diff(prev_acc[c.vae].to_numpy(), prev_acc[c.alg2].to_numpy(), paired=True)
        )
        now_says = ranking(paired(c.scores, "higgins_accuracy", c.vae, c.alg2))
        out["before_after_text"] = (
            "On the first, undertrained models the Higgins metric said, of "
            f"the VAE against Algorithm 2's VAE/GAN: {prev_says} (VAE "
            f"{mean_accuracy(prev, c.vae):.2f}, VAE/GAN {mean_accuracy(prev, c.alg2):.2f}); "
            f"on the stored models it says: {now_says}. "
            + (
                "The verdict did not change."
                if prev_says == now_says
                else "The verdict changed with training."
            )
        )
    else:
        out["before_after_text"] = "(not compared at smoke scale)"
    return out


def known_result(longer, beta_gain):
    """The known result the rankings rest on (Locatello et al. 2019): the β-VAE above the VAE
    on MIG and reaching 0.1, as the interval of min(gain, β-VAE's MIG − 0.1) over metric
    seeds; ``None`` where the longer models are not scored (``beta_gain`` is ``None``)."""
    from thesis_rl.core import stats

    if beta_gain is None:
        return None
    b4, b1 = values(longer, BETA, "mig"), values(longer, PLAIN, "mig")
    return stats.ci(np.minimum(b4 - b1, b4 - 0.1))


def _text(e, spec: str = ".3f") -> str:  # "value [low, high] (Student-t, n = 10)"
    from thesis_rl.repro import report

    return report.interval_text(e, spec, show_kind=True, show_n=True)


def answer_values(c: Comparison, beta_check) -> dict[str, Any]:
    """The answer of "What we found" (``answer_text``, Markdown) and the intervals it quotes:
    whether the known-result check passes, VAE − VAE/GAN in Higgins accuracy and in the final
    cross-entropy, and the noise encoder's accuracy."""
    from IPython.display import Markdown

    passes = beta_check is not None and beta_check.low > 0
    answer = (
        "The metrics can rank the models: the β-VAE recovers the known "
        "result, more disentangled than the VAE on MIG"
        if passes
        else "The β-VAE does not yet recover the known result (a MIG above the "
        "VAE's that reaches 0.1), so the metrics cannot rank the VAE against "
        "the VAE/GAN, and the verdicts below are `model check failed`"
        if beta_check is not None
        else "The known result a ranking rests on (the β-VAE more disentangled "
        "than the VAE on MIG) is not measured at this scale, so these runs "
        "cannot say whether the metrics rank the models by disentanglement"
    )
    measured = beta_check is not None
    return {
        "answer_text": Markdown(answer),
        "acc_diff_text": _text(c.diffs["Higgins (acc.)"]),
        "acc_noise": mean_accuracy(c.scores, "noise"),
        "ce_diff_text": _text(c.ce_diff),
        "beta_check_text": _text(beta_check) if measured else "not measured at this scale",
        "check_word": "passes" if passes else "fails" if measured else "is not measured",
    }


def known_result_claim(beta_check, runs: Sequence[Any]):
    """The known-result check as a claim (``ch4.check.beta_vae_beats_vae_mig``), on the longer
    models' metric runs among ``runs``."""
    from thesis_rl.repro import claims

    return claims.Claim(
        id="ch4.check.beta_vae_beats_vae_mig",
        source="§4.4 (a validity check, ours; Locatello et al. 2019)",
        kind="check",
        statement="the beta-VAE is more disentangled than the VAE on MIG and reaches a MIG of 0.1",
        measure="min(beta-VAE minus VAE, beta-VAE minus 0.1) in MIG, "
        f"paired over {beta_check.n} metric seeds; 37,000-update models, "
        "one of each; > 0 passes",
        ours=beta_check,
        scale="paper",
        section="dsprites-known-result",
        runs=[r.path for r in runs if "longer_vaes" in str(r.path)]
        + [f"data/dsprites/{m}.json.gz" for m in LONGER],
    )


def fig411_measure(metrics, n_seeds: int, vae_steps: int, vaegan_steps: int, vaegan: str) -> str:
    """How Fig. 4.11's claims are measured: the metric, its seeds and sizes (``metrics``, a
    ``MetricConfig``), and the models' training (one of each, their updates)."""
    return (
        "Higgins et al. (2017a) classifier metric on generated dSprites (5 "
        f"factors), paired over {n_seeds} metric seeds, "
        f"{metrics.higgins_epochs} classifier epochs, L = "
        f"{metrics.higgins_pairs}; one trained model each "
        f"({vae_steps} VAE, {vaegan_steps} VAE/GAN updates); VAE/GAN = {vaegan}"
    )


def fig411_claims(c: Comparison, measure: str, evidence: Mapping[str, Any], scale: str) -> list:
    """Fig. 4.11's two orderings (the classifier's final cross-entropy and its accuracy) and
    §4.3.2's metric mismatch, with Algorithm 2 as printed as another reading where it is not the
    ranked VAE/GAN; ``measure`` says how, ``evidence`` holds the section, runs and checks."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims

    printed = {"ce": (), "acc": ()}  # Algorithm 2 as printed, where not ranked
    if c.alg2 in c.other:
        name = "Algorithm 2 as printed (its discriminator barely steps)"
        final_ce = c.curves[c.curves.epoch == c.curves.epoch.max()].pivot(
            index="seed", columns="representation", values="eval_ce"
        )
        printed = {
            "ce": (
                claims.Reading(
                    name=name,
                    ours=stats.ci_diff(
                        final_ce[c.alg2].to_numpy(), final_ce[c.vae].to_numpy(), paired=True
                    ),
                    measure="as above, that VAE/GAN minus VAE",
                ),
            ),
            "acc": (
                claims.Reading(
                    name=name,
                    ours=c.reading_diffs[f"Higgins (acc.), vs {c.alg2}"],
                    measure="as above, VAE minus that VAE/GAN",
                ),
            ),
        }
    n_disagree = float(len(c.disagree))
    return [
        claims.Claim(
            id="ch4.fig4_11.vae_lower_metric_error",
            source="§4.3.2, Fig. 4.11",
            kind="ordering",
            statement=(
                "The graph shows that the VAE outperforms VAE/GAN "
                "(classification error of the metric classifier)"
            ),
            measure="final held-out cross-entropy, VAE/GAN minus VAE; " + measure,
            ours=c.ce_diff,
            scale=scale,
            **evidence,
            unit="nats",
            other_readings=printed["ce"],
        ),
        claims.Claim(
            id="ch4.fig4_11.vae_higher_metric_accuracy",
            source="§4.3.2, Fig. 4.11",
            kind="ordering",
            statement=(
                "The graph shows that the VAE outperforms VAE/GAN (Higgins et "
                "al. disentanglement metric)"
            ),
            measure="held-out accuracy, VAE minus VAE/GAN; " + measure,
            ours=c.diffs["Higgins (acc.)"],
            scale=scale,
            **evidence,
            other_readings=printed["acc"],
        ),
        claims.Claim(
            id="ch4.s4_3_2.metrics_mismatch",
            source="§4.3.2 (citing Zaidi et al. 2020)",
            kind="shape",
            statement="there are mismatches between several different metrics",
            measure=(
                "number of the FactorVAE / MIG / DCI-D rankings of VAE vs "
                "VAE/GAN whose paired 95 % CI excludes 0 on the opposite side "
                "to "
                "the Higgins metric's (a count; no interval)"
            ),
            ours=stats.Estimate(n_disagree, n_disagree, n_disagree, 3),
            scale=scale,
            **evidence,
            note="0 means no significant disagreement was measured",
        ),
    ]


def claims_table(records: Sequence[Any]):
    """The recorded claims with our interval and verdict, one row each."""
    import pandas as pd

    from thesis_rl.repro import claims

    return pd.DataFrame(
        {
            "claim": [c.id for c in records],
            "ours": [str(c.ours) for c in records],
            "verdict": [claims.verdict_label(c) for c in records],
        }
    )
