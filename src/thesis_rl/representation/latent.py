"""PPO on frozen latent codes of CarRacing frames (thesis §4.3.2, Figs. 4.7 and 4.9, Table 4.1).

The agent of §4.3.2 does not see pixels: each frame goes through the encoder of a VAE or
VAE/GAN trained beforehand on random-policy frames (§4.3.1), and the agent observes the
16-dimensional code, the last four codes concatenated (Table 4.1, "Image stacking 4";
Fig. 4.7). The encoders stay frozen while PPO learns. What is here, top to bottom:

- **Codes** (:class:`PixelEncoder`,
  :class:`~thesis_rl.representation.latent_controls.StateEncoder`): the posterior mean mu of a
  trained :mod:`thesis_rl.representation.generative` model loaded from a stored stem
  (:func:`load_encoder`), and two controls the thesis does not have: an *untrained*
  encoder of the same architecture with a seeded random initialisation
  (:func:`random_encoder`), and the *ground-truth state* of the simulation
  (:class:`~thesis_rl.representation.latent_controls.StateEncoder`, the variables of
  :func:`thesis_rl.representation.carracing.car_state`, scaled to about unit range). A control
  tells how much of an arm's return is due to what the generative model learned, rather than
  to any fixed projection of the frame (random) or to perfect knowledge of the state (state).
- :class:`LatentObservation` / :func:`make_latent_env` -- CarRacing as the agent of
  Fig. 4.7 sees it: a 64-d Box observation of four stacked 16-d codes.
- :class:`LatentRLConfig` -- one arm of Fig. 4.9: its codes, composed with Table 4.1's PPO
  (:data:`TABLE41_PPO`, a :class:`~thesis_rl.rl.ppo.PPOConfig`) and environment (a
  :class:`~thesis_rl.representation.carracing.CarRacingConfig`); the runs themselves (train,
  store, read back) are :mod:`thesis_rl.repro.latent_runs`.
- :class:`FrameDataset`, :func:`carracing_model_config` -- the frames of stored rollouts and
  the VAE and VAE/GAN of §4.3.1 trained on them (3 channels, Gaussian likelihood, z = 16,
  minibatch 100, learning rate 1e-4 for all networks: Table 4.1).

Counting. In this code one PPO *step* is one *decision*: an action held for 8 frames
(Table 4.1, "Action repeat 8"). Table 4.1's horizon T = 2000 therefore collects 2000
decisions (16,000 frames) per update; ``ppo.total_steps`` budgets count decisions too. The
thesis does not say whether its horizon counted frames or decisions.

Command line: ``thesis-rl run carracing_models`` trains the models, ``thesis-rl run
carracing_ppo`` the PPO arms (:mod:`thesis_rl.repro.runners`).
"""

from __future__ import annotations

import collections
import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from thesis_rl.core.results import load_checkpoint, stored_path
from thesis_rl.core.validation import check_field_types
from thesis_rl.representation import carracing as cr
from thesis_rl.representation import generative as gen
from thesis_rl.representation.latent_controls import (  # noqa: F401  (read from here too)
    STATE_SCALES,
    BlindEncoder,
    DrivingStateEncoder,
    StateEncoder,
)
from thesis_rl.rl.ppo import PPOConfig

LATENT_DIM = 16
"""size of the codes z (Table 4.1, "Latent dimension")"""
STACK = 4
"""codes concatenated into one observation (Table 4.1, "Image stacking"; Fig. 4.7)"""
ARMS = ("vae", "vaegan", "vae_pixel", "random", "state", "blind")
"""the encoders PPO is trained on: the thesis's two (Fig. 4.9), the pixel-weighted VAE, and our
controls (:mod:`thesis_rl.representation.latent_controls`): an untrained encoder, the
ground-truth state and a blind agent"""
PIXEL_ARMS = ("vae", "vaegan", "vae_pixel")
"""the arms whose codes come from a stored, trained model"""


# ============================================================================ codes
class PixelEncoder:
    """A frozen image encoder: 64 x 64 RGB frames -> posterior means mu (the codes of §4.3.2).

    ``encoder``: a 3-channel :class:`thesis_rl.representation.generative.Encoder`; ``name`` says
    where it came from. :meth:`encode_frames` codes stored frames in batches; :meth:`encode` codes
    one frame as the wrapper needs it (the ``env`` argument is unused, for the same interface as
    :class:`~thesis_rl.representation.latent_controls.StateEncoder`).
    """

    def __init__(
        self,
        encoder: gen.Encoder,
        name: str,
        shift: np.ndarray | None = None,
        scale: np.ndarray | None = None,
    ):
        if encoder.channels != 3:
            raise ValueError(
                f"{name}: a CarRacing encoder needs 3 input channels (RGB), "
                f"this one has {encoder.channels}"
            )
        self.encoder = encoder.eval()
        for p in self.encoder.parameters():
            p.requires_grad_(False)
        self.dim = encoder.head[-1].out_features // 2
        self.name = name
        self.shift = (
            np.zeros(self.dim, np.float32) if shift is None else np.asarray(shift, np.float32)
        )
        self.scale = (
            np.ones(self.dim, np.float32) if scale is None else np.asarray(scale, np.float32)
        )
        if (
            self.shift.shape != (self.dim,)
            or self.scale.shape != (self.dim,)
            or not np.all(self.scale > 0)
        ):
            raise ValueError(f"{name}: shift and scale must be ({self.dim},) with scale > 0")

    def standardised(self, frames: np.ndarray) -> PixelEncoder:
        """This encoder with standardised codes.

        Codes shifted and scaled to mean 0, std 1 per dimension over ``frames`` (N, 64, 64, 3).
        """
        z = self.encode_frames(frames)
        if len(z) < 2:
            raise ValueError(f"need at least 2 frames to standardise codes, got {len(z)}")
        mean, std = (z * self.scale + self.shift).mean(0), (z * self.scale).std(0)
        return PixelEncoder(
            self.encoder,
            f"{self.name}, standardised on {len(z)} frames",
            mean,
            np.maximum(std, 1e-6),
        )

    def encode_frames(self, frames: np.ndarray, batch: int = 500) -> np.ndarray:
        """Stored frames (N, 64, 64, 3) uint8 -> codes (N, d) float32.

        The codes are mu, shifted and scaled if standardised.
        """
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[1:] != (gen.IMAGE_SIZE, gen.IMAGE_SIZE, 3):
            raise ValueError(
                f"frames must be (N, 64, 64, 3) uint8 (carracing.preprocess), "
                f"got shape {frames.shape}"
            )
        out = [
            gen.encode(self.encoder, cr.to_model_input(frames[i : i + batch]))
            for i in range(0, len(frames), batch)
        ]
        if not out:
            return np.zeros((0, self.dim), np.float32)
        return ((np.concatenate(out) - self.shift) / self.scale).astype(np.float32)  # (N, d)

    def encode(self, frame: np.ndarray, env: Any = None) -> np.ndarray:
        """One frame (64, 64, 3) uint8 -> its code (d,) float32."""
        return self.encode_frames(np.asarray(frame)[None])[0]


def load_encoder(stem: str | os.PathLike, latent_dim: int = LATENT_DIM) -> PixelEncoder:
    """The frozen encoder of a stored model.

    The model is the one stored by :func:`thesis_rl.representation.generative.save_trained` at
    ``stem``. ``stem`` names ``<stem>.pt`` (weights) and ``<stem>.json.gz`` (provenance). A missing
    file is a ``FileNotFoundError``; a model that cannot code CarRacing frames (not 3 channels,
    e.g. a dSprites model, or a latent size other than ``latent_dim``) or whose weights do not fit
    its own configuration is a ``ValueError`` naming the file.
    """
    stem = Path(stem)
    for suffix in (".pt", ".json.gz"):
        if not stored_path(stem.with_name(stem.name + suffix)).is_file():
            raise FileNotFoundError(
                f"{stem}{suffix}: no such file; train the model first with "
                "`thesis-rl run carracing_models --scale book --out-dir data`"
            )
    state = load_checkpoint(f"{stem}.pt")
    cfg = state.get("cfg", {}) if isinstance(state, dict) else {}
    if cfg.get("channels") != 3:
        raise ValueError(
            f"{stem}.pt: a model of {cfg.get('channels')}-channel images; CarRacing frames need a "
            "3-channel (RGB) model (a dSprites model is 1-channel)"
        )
    if cfg.get("latent_dim") != latent_dim:
        raise ValueError(
            f"{stem}.pt: latent size {cfg.get('latent_dim')}, expected {latent_dim} (Table 4.1)"
        )
    try:
        model = gen.load_trained(stem)
    except (
        RuntimeError,
        TypeError,
        KeyError,
    ) as exc:  # state dict of other shapes, or a config of other fields
        raise ValueError(
            f"{stem}.pt: the weights do not fit the model's own configuration ({exc})"
        ) from exc
    return PixelEncoder(model.encoder, f"{cfg.get('model')} {stem}")


def random_encoder(seed: int, latent_dim: int = LATENT_DIM) -> PixelEncoder:
    """An untrained encoder of the same architecture (ours, a control), initialised from ``seed``.

    PyTorch's default initialisation, drawn from a private generator so that global RNG state is
    untouched; the batch-norm layers, never trained, are the identity in eval mode.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        enc = gen.Encoder(latent_dim, channels=3)
    return PixelEncoder(enc, f"random (seed {seed})")


# ========================================================================== the agent's observation
class LatentObservation(cr.gym.Wrapper):
    """Frames -> codes -> the last ``stack`` codes concatenated, oldest first (Fig. 4.7; Table 4.1).

    Each observation of the wrapped CarRacing env (one per decision) is preprocessed as the models'
    training frames were (:func:`thesis_rl.representation.carracing.preprocess`: 64 x 64,
    indicator bar removed) and coded by ``encoder`` (anything with ``dim`` and
    ``encode(frame, env) -> (dim,)``). The observation is a (stack * dim,) float32 Box:
    [z_{t-3}, z_{t-2}, z_{t-1}, z_t]. At reset the first code fills all ``stack`` slots.
    ``info["frame"]`` holds the 64 x 64 frame.
    """

    def __init__(
        self,
        env: cr.gym.Env,
        encoder: Any,
        stack: int = STACK,
        image_size: int = 64,
        indicator: str = "mask",
    ):
        super().__init__(env)
        if stack < 1:
            raise ValueError(f"stack must be >= 1, got {stack}")
        self.encoder, self.stack, self.image_size, self.indicator = (
            encoder,
            stack,
            image_size,
            indicator,
        )
        self.codes: collections.deque = collections.deque(maxlen=stack)
        self.observation_space = cr.gym.spaces.Box(
            -np.inf, np.inf, (stack * encoder.dim,), np.float32
        )

    def _code(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        frame = cr.preprocess(np.asarray(obs)[None], self.image_size, self.indicator)[
            0
        ]  # (S, S, 3) uint8
        z = np.asarray(self.encoder.encode(frame, self.env), np.float32).reshape(-1)  # (d,)
        if z.shape != (self.encoder.dim,):
            raise ValueError(
                f"encoder {getattr(self.encoder, 'name', '?')} gave a code of shape {z.shape}, "
                f"expected ({self.encoder.dim},)"
            )
        return frame, z

    def _observation(self) -> np.ndarray:
        return np.concatenate(list(self.codes)).astype(np.float32)  # (stack * d,), oldest first

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        frame, z = self._code(obs)
        self.codes.clear()
        self.codes.extend([z] * self.stack)
        return self._observation(), {**info, "frame": frame}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        frame, z = self._code(obs)
        self.codes.append(z)
        return self._observation(), reward, terminated, truncated, {**info, "frame": frame}


def make_latent_env(
    encoder: Any, cfg: cr.CarRacingConfig = cr.CarRacingConfig(), stack: int = STACK
) -> LatentObservation:
    """:func:`thesis_rl.representation.carracing.make_env` seen through ``encoder``.

    The env has action repeat 8 and is seen ``stack`` codes deep. The action space is
    CarRacing's: steer [-1, 1], gas [0, 1], brake [0, 1] (PPO clips its Gaussian samples to it).
    An encoder that reads no frame (``reads_frames = False``: the state, the blind agent) gets
    an env that draws none (``CarRacingConfig(frames=False)``: the same physics, rewards and
    ends, a black frame).
    """
    if not getattr(encoder, "reads_frames", True):
        cfg = dataclasses.replace(cfg, frames=False)
    return LatentObservation(cr.make_env(cfg), encoder, stack, cfg.image_size, cfg.indicator)


# ============================================================================ PPO on codes
TABLE41_PPO = PPOConfig(
    env_id=cr.ENV_ID,
    total_steps=400_000,
    horizon=2000,
    minibatch_size=128,
    learning_rate=1e-3,
    gamma=0.99,
    hidden_size=100,
    gae_lambda=0.98,
    clip_eps=0.1,
    update_epochs=10,
    checkpoint_every=5,
)
"""PPO on codes (§4.3.2): Table 4.1's values where it gives them, the rest ours
(:data:`TABLE41_SOURCES` says which). One PPO step is one decision (8 frames), so
``total_steps`` and ``horizon`` count decisions; fields not set here are PPOConfig's defaults."""

TABLE41_SOURCES: dict[str, str] = {
    "ppo.total_steps": "decisions of training, each 8 frames (ours: the thesis gives no budget; "
    "200 updates of T = 2000)",
    "ppo.horizon": 'decisions collected before each update (Table 4.1, "Horizon (T)"; here '
    "decisions, not frames)",
    "ppo.minibatch_size": "minibatch of the policy update (Table 4.1)",
    "ppo.learning_rate": "Adam learning rate of the policy and value networks (Table 4.1, "
    '"Learning rate for the policy learning")',
    "ppo.gamma": "discount (Table 4.1)",
    "ppo.clip_eps": 'PPO clip epsilon (Table 4.1, "Clipping parameter")',
    "ppo.gae_lambda": "GAE lambda (ours: Table 4.1 gives none; Table 3.2's value, Chapter 3's PPO)",
    "ppo.hidden_size": "width of the two hidden layers of policy and value networks (ours: Table "
    "3.2's, Chapter 3)",
    "ppo.update_epochs": "passes over each horizon per update (ours: as Chapter 3's PPO, Schulman "
    "et al. 2017)",
    "ppo.checkpoint_every": "updates between checkpoints of a run (ours)",
    "env.action_repeat": 'frames per decision (Table 4.1, "Action repeat")',
    "env.max_episode_steps": "frames per episode before truncation (gymnasium's CarRacing-v3 "
    "limit: 125 decisions)",
}
"""where each PPO and environment value of :class:`LatentRLConfig` comes from, by dotted field
name: :data:`TABLE41_PPO` and :class:`~thesis_rl.representation.carracing.CarRacingConfig` are
shared with other chapters, so their own field docstrings cite Table 3.2 or the environment;
this is the CarRacing chapter's reading (its table:
:func:`thesis_rl.repro.latent_runs.hyperparameter_table`)"""


@dataclass(frozen=True)
class LatentRLConfig:
    """PPO on codes for one arm of Fig. 4.9: the arm's codes, and the PPO learner and environment
    it composes. Defaults are Table 4.1 where it gives a value (:data:`TABLE41_SOURCES`).

    Counting: one PPO step is one *decision*, an action held for 8 frames, so
    ``ppo.total_steps`` and ``ppo.horizon`` count decisions (``ppo.total_steps = 400_000`` is
    3.2M frames). Smaller runs replace nested fields by dotted name
    (:func:`thesis_rl.core.scale.replace_fields`, e.g. ``{"ppo.total_steps": 100_000}``).
    """

    arm: Literal["vae", "vaegan", "vae_pixel", "random", "state", "blind"] = "vaegan"
    """which codes the agent sees: the thesis's 'vae' and 'vaegan' (Fig. 4.9), the pixel-weighted
    VAE 'vae_pixel', or our controls 'random', 'state', 'blind' (:data:`ARMS`)"""
    state: Literal["car", "driving"] = "car"
    """what the 'state' arm reads: 'car', the probes' five variables (the stored runs;
    :class:`~thesis_rl.representation.latent_controls.StateEncoder`), or 'driving', what a driver
    needs (:class:`~thesis_rl.representation.latent_controls.DrivingStateEncoder`)"""
    stack: int = STACK
    """codes per observation (Table 4.1, "Image stacking")"""
    latent_dim: int = LATENT_DIM
    """size of each code of the vae, vaegan and random arms (Table 4.1)"""
    calibration_decisions: int = 100
    """decisions of each rollout whose frames standardise the codes (ours, see ``arm_encoder``)"""
    calibration_rollouts: int = 1
    """random-policy rollouts (each on its own track) whose frames standardise the codes"""
    standardise: Literal["random", "all"] = "random"
    """whose codes are standardised over that rollout: 'random', only the untrained encoder's
    (the stored Fig. 4.9 runs; the thesis feeds its trained codes raw), or 'all', every pixel
    arm's, so that no arm's inputs are treated differently (ours)"""
    ppo: PPOConfig = TABLE41_PPO
    """the learner (:data:`TABLE41_PPO`); its steps are decisions and its ``env_id`` only names
    the run (:meth:`ppo_for_arm`)"""
    env: cr.CarRacingConfig = cr.CarRacingConfig()
    """the environment (Table 4.1: action repeat 8, 64 x 64 frames, indicator masked)"""

    def __post_init__(self) -> None:
        check_field_types(self)
        if self.arm not in ARMS:
            raise ValueError(f"arm must be one of {ARMS}, got {self.arm!r}")
        if self.standardise not in ("random", "all"):
            raise ValueError(f"standardise must be 'random' or 'all', got {self.standardise!r}")
        if self.state not in ("car", "driving"):
            raise ValueError(f"state must be 'car' or 'driving', got {self.state!r}")
        if self.calibration_rollouts < 1:
            raise ValueError(f"calibration_rollouts must be >= 1, got {self.calibration_rollouts}")
        if min(self.stack, self.latent_dim, self.calibration_decisions) < 1:
            raise ValueError(
                f"stack, latent_dim and calibration_decisions must be >= 1, got {self.stack}, "
                f"{self.latent_dim}, {self.calibration_decisions}"
            )
        for name, cls in (("ppo", PPOConfig), ("env", cr.CarRacingConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(
                    f"LatentRLConfig.{name} must be a {cls.__name__}, got {getattr(self, name)!r}"
                )
        # PPOConfig and CarRacingConfig check their own fields (e.g. total_steps >= horizon)

    def ppo_for_arm(self) -> PPOConfig:
        """``ppo`` as :func:`thesis_rl.rl.ppo.train` runs it: ``env_id`` names the arm
        (``CarRacing-v3/<arm>``), as in the run's checkpoints."""
        return dataclasses.replace(self.ppo, env_id=f"{cr.ENV_ID}/{self.arm}")


MODEL_STEMS: dict[str, str] = {
    "vae": "data/carracing_models/vae_book_s0",
    "vaegan": "data/carracing_models/vaegan_book_s0",
}
"""where the arms find the trained models, relative to the checkout: the stored ``book`` models
of ``thesis-rl run carracing_models`` (``data/carracing_models/<model>_book_s0``)"""


CALIBRATION_SEED = 1_000_000
"""the random arm's codes are standardised on the frames of the random-policy rollout of seed
CALIBRATION_SEED + run seed (ours: a track no training rollout of ``carracing.collect`` with fewer
than a million rollouts uses)"""


def arm_encoder(
    arm: str,
    seed: int,
    stems: Mapping[str, str | os.PathLike] = MODEL_STEMS,
    latent_dim: int = LATENT_DIM,
    calibration_decisions: int = 100,
    standardise: str = "random",
    *,
    calibration_rollouts: int = 1,
    state: str = "car",
) -> PixelEncoder | StateEncoder | DrivingStateEncoder | BlindEncoder:
    """The encoder of an arm.

    A stored model (vae, vaegan, vae_pixel), a random one seeded by the run (random), the state
    (``state``: 'car' or 'driving', :class:`LatentRLConfig`'s field) or the blind agent's
    constant (``latent_dim`` zeros).

    The random arm's codes are standardised per dimension (mean 0, std 1) over the frames of one
    random-policy rollout of ``calibration_decisions`` decisions (:data:`CALIBRATION_SEED`; with
    ``calibration_rollouts`` = k > 1, the first ``calibration_decisions`` of each of k rollouts
    on k tracks, seeds CALIBRATION_SEED + 1000 j + seed): an
    untrained encoder's raw codes differ between frames by a few hundredths only, while a VAE's
    posterior means have about unit spread (the N(0, I) prior); PPO, which does not normalise
    its inputs, would otherwise see an almost constant observation. With ``standardise="random"``
    the trained models' codes are used as they are, as the thesis does; with ``"all"`` they are
    standardised over the same rollout (the state is never standardised)."""
    if standardise not in ("random", "all"):
        raise ValueError(f"standardise must be 'random' or 'all', got {standardise!r}")

    def calibration_frames() -> np.ndarray:
        seeds = [CALIBRATION_SEED + 1000 * j + seed for j in range(calibration_rollouts)]
        return np.concatenate(
            [cr.rollout(s, max_decisions=calibration_decisions)["frames"] for s in seeds]
        )

    if arm in PIXEL_ARMS:
        if arm not in stems:
            raise ValueError(
                f"no stored model given for arm {arm!r}; pass stems={{'{arm}': 'path/stem'}}"
            )
        encoder = load_encoder(stems[arm], latent_dim)
        return encoder.standardised(calibration_frames()) if standardise == "all" else encoder
    if arm == "random":
        return random_encoder(seed, latent_dim).standardised(calibration_frames())
    if arm == "state":
        if state not in ("car", "driving"):
            raise ValueError(f"state must be 'car' or 'driving', got {state!r}")
        return StateEncoder() if state == "car" else DrivingStateEncoder()
    if arm == "blind":
        return BlindEncoder(latent_dim)
    raise ValueError(f"arm must be one of {ARMS}, got {arm!r}")


# ============================================================================ training the models
class FrameDataset:
    """Frames of stored rollouts for training the models of §4.3.1, with ``sample(n, rng)``.

    ``rollouts``: a folder of shards (:func:`thesis_rl.representation.carracing.collect`). The
    last ``holdout`` rollouts (by index) are held out for figures and probes and never trained
    on; ``train`` selects which part this dataset holds. The frames stay uint8 in memory
    ((N, 64, 64, 3): 12 KB each, 3 GB for 2,000 whole rollouts, twice that for a moment while
    loading) and become (n, 3, 64, 64) float32 in [0, 1] per sample. :meth:`fingerprint` names
    the frames for training checkpoints (:func:`thesis_rl.representation.generative.train`).
    """

    def __init__(
        self,
        rollouts: str | os.PathLike,
        *,
        holdout: int = 100,
        train: bool = True,
        max_rollouts: int | None = None,
    ):
        folder = Path(rollouts)
        if not folder.is_dir():
            raise FileNotFoundError(
                f"{folder}: no such rollout folder (collect it with "
                "`thesis-rl run carracing_rollouts --scale book`)"
            )
        paths = sorted(folder.glob("rollout_*.npz"))[:max_rollouts]
        if not paths:
            raise cr.ShardError(f"{folder}: no rollout shards in this folder")
        if not 0 <= holdout < len(paths):
            raise ValueError(
                f"holdout must be in [0, {len(paths) - 1}] for {len(paths)} rollouts, got {holdout}"
            )
        cut = len(paths) - holdout
        self.paths = paths[:cut] if train else paths[cut:]
        shards = [
            cr.load_shard(p)["frames"] for p in self.paths
        ]  # keep only the frames of each shard
        self.frames = np.concatenate(shards)  # (N, S, S, 3) uint8
        if self.frames.shape[1:] != (gen.IMAGE_SIZE, gen.IMAGE_SIZE, 3):
            raise ValueError(
                f"{folder}: frames of shape {self.frames.shape[1:]}, the models need (64, 64, 3)"
            )
        self.rollout = np.concatenate(
            [np.full(len(f), i) for i, f in enumerate(shards)]
        )  # (N,) index in paths
        self._fingerprint: dict[str, Any] | None = None

    def __len__(self) -> int:
        return len(self.frames)

    def fingerprint(self) -> dict[str, Any]:
        """What identifies these frames (the shards' names, frames per rollout and the SHA-256 of
        all frames), so that a training checkpoint is never resumed on other frames, e.g. after
        more rollouts were collected into the folder. The folder's own path is left out: a moved
        folder holds the same data. Computed once (about 2 s per GB of frames)."""
        if getattr(self, "_fingerprint", None) is None:
            import hashlib

            self._fingerprint = {
                "type": "FrameDataset",
                "rollouts": [p.name for p in self.paths],
                "frames_per_rollout": np.bincount(self.rollout, minlength=len(self.paths)).tolist(),
                "sha256": hashlib.sha256(np.ascontiguousarray(self.frames).data).hexdigest(),
            }
        return dict(self._fingerprint)

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, None]:
        """``n`` frames drawn uniformly with replacement: ((n, 3, 64, 64) float32 in [0, 1],
        None). The dataset keeps no state: every draw comes from ``rng``."""
        return cr.to_model_input(self.frames[rng.integers(0, len(self.frames), size=n)]), None


def carracing_model_config(model: str, total_steps: int, **overrides: Any) -> gen.GenerativeConfig:
    """The models of §4.3.1: 3 channels, Gaussian likelihood, z = 16, minibatch 100, learning rate
    1e-4 for all networks (Table 4.1); ``overrides`` replaces any field of
    :class:`thesis_rl.representation.generative.GenerativeConfig`, these included (e.g. a smaller
    ``minibatch_size`` for a test)."""
    table41 = dict(
        latent_dim=LATENT_DIM,
        channels=3,
        likelihood="gaussian",
        minibatch_size=100,
        learning_rate=1e-4,
    )
    return gen.GenerativeConfig(
        **{**table41, **overrides, "model": model, "total_steps": total_steps}
    )
