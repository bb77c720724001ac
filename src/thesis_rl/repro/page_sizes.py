"""The sample sizes of the CarRacing page's measurements (the setting ``"carracing/page"`` of
:mod:`thesis_rl.repro.settings`, which scales them)."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class CarRacingPage:
    """How much of the held-out data each measurement of the CarRacing page uses (ours)."""

    recon_stride: int = 4
    """every how many frames of a rollout are reconstructed for the pixel and sharpness scores"""
    probe_stride: int = 2
    """every how many frames of a rollout enter the probes"""
    split_seeds: int = 5
    """train/test splits of the rollouts for the probes (the CI is over these)"""
    tsne_frames: int = 900
    """held-out frames in each t-SNE map (below 1,000 openTSNE uses exact neighbours and
    Barnes-Hut: faster here)"""
    thumbnails: int = 30
    """frame thumbnails drawn on each static map"""
    interactive_points: int = 400
    """points of the interactive map (each carries a 64 x 64 PNG)"""
    horizons: tuple = (1, 5, 10)
    """open-loop prediction horizons of the forward model (decisions)"""
    context: int = 8
    """true codes read before predicting"""
    n_boot: int = 2000
    """bootstrap resamples per interval"""
    ppo_seeds: tuple = (0, 1, 2)
    """training seeds of each PPO arm of Fig. 4.9 (the thesis's three)"""
    final_episodes: int = 100
    """the last episodes of a run whose mean return scores it (ours, the end of Fig. 4.9's
    curves)"""
    smooth: int = 20
    """episodes in the trailing mean of Fig. 4.9's curves"""
