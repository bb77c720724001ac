"""The health check of Fig. 4.9's learner: its readings change one suspect each, its table reads
what each update did, and a learner whose updates overshoot is not called healthy."""

from __future__ import annotations

import numpy as np

from thesis_rl.core.results import Run
from thesis_rl.repro import experiments, ppo_health
from thesis_rl.repro.recipes import HEALTH_DECISIONS, HEALTH_READINGS


def _run(clip: list[float], rms: float = 1.0) -> Run:
    n = len(clip)
    curve = {
        "update": list(range(1, n + 1)),
        "approx_kl": [0.01] * n,
        "clip_fraction": clip,
        "obs_rms": [rms] * n,
        "obs_max": [rms * 3] * n,
        "value_loss": [1.0] * n,
    }
    return Run(meta={"curve": curve}, table={"return": np.zeros(1)})


def test_each_reading_changes_one_thing_and_runs_six_updates():
    variants = experiments.get("ch4_health").variants("paper")
    assert list(variants) == [name for name, _, _ in HEALTH_READINGS]
    for name, arm, change in HEALTH_READINGS:
        assert len(change) <= 1, name
        assert (
            variants[name]["arm"] == arm and variants[name]["ppo.total_steps"] == HEALTH_DECISIONS
        )
    assert HEALTH_DECISIONS == 6 * 2000
    assert "encoders" not in variants["blind"]  # the blind agent reads no encoder


def test_the_table_averages_updates_and_flags_overshooting():
    table = ppo_health.health_table(
        {"vae": _run([0.5, 0.7], rms=3.0), "state": _run([0.1, 0.2], rms=0.3)}
    )
    assert table.loc["vae", "clip_fraction"] == 0.6 and not table.loc["vae", "healthy"]
    assert table.loc["state", "healthy"] and table.loc["state", "obs_max"] == 0.3 * 3
    assert table.loc["vae", "changes"] == "nothing" and table.loc["vae", "updates"] == 2
    pooled = ppo_health.health_table({"grid vae": [_run([0.5]), _run([0.7, 0.9])]})
    assert pooled.loc["grid vae", "runs"] == 2 and pooled.loc["grid vae", "updates"] == 3
    assert np.isclose(pooled.loc["grid vae", "clip_fraction"], 0.7)
    old = _run([0.2])
    del old.meta["curve"]["obs_rms"]  # a curve from before the input scale was recorded
    assert np.isnan(ppo_health.health_table({"vae": old}).loc["vae", "obs_rms"])


def test_the_finding_follows_the_numbers():
    def table(vae_rms, calib_rms, lr_clip):
        runs = {name: _run([0.3]) for name, _, _ in HEALTH_READINGS}
        runs["vae"], runs["vae_calib10"] = _run([0.34], vae_rms), _run([0.32], calib_rms)
        runs["vae_lr3e-4"] = _run([lr_clip], vae_rms)
        return ppo_health.health_table(runs)

    text = ppo_health.health_text(table(3.0, 1.5, 0.16))
    assert "was a defect" in text and "not a defect" in text
    text = ppo_health.health_text(table(1.5, 1.5, 0.33))
    assert "about the spread of ten" in text and "inconclusive" in text
    partial = ppo_health.health_table({"vae": _run([0.3])})
    assert "not all stored" in ppo_health.health_text(partial)
