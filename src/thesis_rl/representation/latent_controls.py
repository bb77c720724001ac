"""The controls of Fig. 4.9 that read no frame (ours): the ground-truth state, in the probes'
five variables (:class:`StateEncoder`) or in the variables a driver needs
(:class:`DrivingStateEncoder`), and a blind agent that sees a constant (:class:`BlindEncoder`).

Each has the interface of :class:`thesis_rl.representation.latent.PixelEncoder` that the
observation wrapper uses (``name``, ``dim``, ``encode(frame, env)``) and ``reads_frames =
False``, so that :func:`thesis_rl.representation.latent.make_latent_env` draws no frame for
them."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from thesis_rl.representation import carracing as cr
from thesis_rl.representation.carracing.driving import DRIVING_SCALES, scaled_driving_state

STATE_SCALES: dict[str, float] = {
    "speed": 50.0,
    "angular_velocity": 5.0,
    "heading_error": float(np.pi),
    "curvature_ahead": float(np.pi),
    "wheels_on_road": 4.0,
}
"""ground-truth variables of the state control and the fixed scales they are divided by (ours:
about unit range for a driving car; heading and curvature in units of pi, wheels as a fraction
of 4)"""


class StateEncoder:
    """The ground-truth control (ours): the simulation's state instead of a code of the frame.

    The variables of :data:`STATE_SCALES` (from
    :func:`thesis_rl.representation.carracing.car_state`), each divided by its scale: a (5,)
    float32 vector. :meth:`encode` reads the env; :meth:`encode_states` reads the arrays stored
    in a rollout shard, so probes can use the same vectors.
    """

    name = "state"
    dim = len(STATE_SCALES)
    reads_frames = False

    def encode(self, frame: np.ndarray, env: Any) -> np.ndarray:
        """The scaled state (5,) float32 of the env's current frame (``frame`` is unused)."""
        s = cr.car_state(env)
        return np.array([s[k] / v for k, v in STATE_SCALES.items()], np.float32)

    def encode_states(self, data: Mapping[str, np.ndarray]) -> np.ndarray:
        """A rollout's stored state arrays (each (T+1,)) -> (T+1, 5) float32."""
        return np.stack(
            [np.asarray(data[k], np.float32) / v for k, v in STATE_SCALES.items()], axis=1
        )


class DrivingStateEncoder:
    """The ground-truth reference that can drive (ours): the scaled variables of
    :func:`thesis_rl.representation.carracing.driving.driving_state`
    (:data:`~thesis_rl.representation.carracing.driving.DRIVING_SCALES`): velocity along and
    across the track, spin, heading error, the signed offset from the centre line, the road's
    turn at five look-aheads, the steering angle and the wheels on the road, a (12,) float32
    vector."""

    name = "driving state"
    dim = len(DRIVING_SCALES)
    reads_frames = False

    def encode(self, frame: np.ndarray, env: Any) -> np.ndarray:
        """The scaled driving state (12,) of the env's current step (``frame`` is unused)."""
        return scaled_driving_state(env)


class BlindEncoder:
    """A blind agent (ours): every observation is the same vector of zeros, so the policy can
    learn only what pays whatever the road does (an open-loop habit, such as a steady throttle).
    The floor a representation must clear before it is said to carry the task."""

    name = "blind (constant input)"
    reads_frames = False

    def __init__(self, dim: int = 16):
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        self.dim = dim

    def encode(self, frame: np.ndarray, env: Any) -> np.ndarray:
        """Zeros (dim,), whatever the frame and the env."""
        return np.zeros(self.dim, np.float32)
