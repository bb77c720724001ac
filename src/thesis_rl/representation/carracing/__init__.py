"""CarRacing-v3, second half of Chapter 4: the environment, its frames and random-policy rollouts.

Thesis Section 4.3 and Table 4.1. The agent sees top-down 96 x 96 RGB frames of
gymnasium's ``CarRacing-v3`` (§4.3; the thesis used ``CarRacing-v0``, whose dynamics
and rewards are the same), resized to 64 x 64 x 3 (Table 4.1, "Input screen size"),
without the indicator bar at the bottom of the frame (§4.3: "the additional
information described above is not used"). Each chosen action is repeated for 8
frames (Table 4.1, "Action repeat"). The VAE and VAE/GAN of §4.3.1 are trained on
frames of 2,000 rollouts of a random policy.

What is here, top to bottom:

- :class:`CarRacingConfig` -- the environment's settings (Table 4.1 defaults).
- :class:`ActionRepeat` -- the plain repeat-k wrapper (the reference), and
  :class:`RenderSkipCarRacing` + :class:`RenderSkipActionRepeat` -- the same
  environment that draws the 96 x 96 state pixels only for the frame the agent
  sees. Gymnasium's ``CarRacing.step`` draws the frame on every physics step
  (``self.state = self._render("state_pixels")``), about 7 of its 8 ms; with an
  action repeat of 8, seven of those eight frames are thrown away. Drawing reads
  the simulation and writes nothing it reads back, so skipping it changes no
  physics, reward or termination; the test suite checks that observations,
  rewards, terminations and truncations are identical to the reference.
- :mod:`~thesis_rl.representation.carracing.render` -- the frame the agent sees, drawn with
  gymnasium's own pygame calls on gymnasium's own floats but with one NumPy transform of all
  polygons and a cull of the off-screen ones (``CarRacingConfig(renderer="culled")``, the
  default; ``"gymnasium"`` keeps gymnasium's drawing). Bit-identical frames, checked by
  :func:`~thesis_rl.representation.carracing.identity.compare_episode` over whole episodes.
  ``CarRacingConfig(frames=False)`` draws no frame at all (every observation is the black
  ``BLANK_FRAME``), for the arms that read none.
- :func:`preprocess` / :func:`to_model_input` -- 96 x 96 x 3 uint8 frames to
  64 x 64 x 3 uint8 (stored) and to (N, 3, 64, 64) float32 in [0, 1] (models).
- :func:`car_state` -- ground-truth variables of the simulation for each frame
  (speed, angular velocity, heading relative to the track, curvature of the road
  ahead, wheels on the road), for probing the learned codes later.
- :class:`RandomPolicy` -- what "a random policy" (§4.3.1) means here.
- :func:`collect` -- rollouts in parallel processes, one compressed ``.npz`` shard
  per rollout, written atomically, resumable; ``thesis-rl run carracing_rollouts`` collects the
  2,000 of §4.3.1.

The indicator bar is the bottom 12 rows of the 96-row frame (``CarRacing._render_indicators``
draws a black band of height 5/40 of the window: true speed, four ABS sensors, the
steering wheel position, the gyroscope and the score). By default it is *masked*
(set to black) before the resize, not cropped: the 64 x 64 frame then has the
thesis's geometry (the whole 96 x 96 frame scaled by 2/3, square pixels, the car
at the same place), its bottom 8 rows are black in every frame and carry no
information, and the score printed in the bar cannot leak into the codes.
``indicator="crop"`` keeps the top 84 rows instead and stretches them to 64 x 64.
"""

from thesis_rl.representation.carracing.env import (
    ACTION_HIGH,
    ACTION_LOW,
    BLANK_FRAME,
    CURVE_LOOKAHEAD_TILES,
    CURVE_THRESHOLD,
    ENV_ID,
    FRAME_SIZE,
    INDICATOR_ROWS,
    SHARD_FORMAT,
    STATE_NAMES,
    ActionRepeat,
    CarRacingConfig,
    RenderSkipActionRepeat,
    RenderSkipCarRacing,
    car_state,
    check_action,
    make_env,
    preprocess,
    to_model_input,
)
from thesis_rl.representation.carracing.env import (
    gym as gym,  # gymnasium, imported once with its Box2D check
)
from thesis_rl.representation.carracing.rollouts import (
    RandomPolicy,
    ShardError,
    collect,
    load_rollouts,
    load_shard,
    rollout,
    rollout_stats,
    save_shard,
    shard_path,
)

__all__ = [
    "ACTION_HIGH",
    "ACTION_LOW",
    "BLANK_FRAME",
    "ActionRepeat",
    "CURVE_LOOKAHEAD_TILES",
    "CURVE_THRESHOLD",
    "CarRacingConfig",
    "ENV_ID",
    "FRAME_SIZE",
    "INDICATOR_ROWS",
    "RandomPolicy",
    "RenderSkipActionRepeat",
    "RenderSkipCarRacing",
    "SHARD_FORMAT",
    "STATE_NAMES",
    "ShardError",
    "car_state",
    "check_action",
    "collect",
    "load_rollouts",
    "load_shard",
    "make_env",
    "preprocess",
    "rollout",
    "rollout_stats",
    "save_shard",
    "shard_path",
    "to_model_input",
]
