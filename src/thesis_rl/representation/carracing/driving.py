"""The state a driver needs: the ground-truth reference of Fig. 4.9 that can drive (ours).

:func:`~thesis_rl.representation.carracing.car_state` reads what the probes of §4.3 ask the codes
for (speed, spin, heading, one look-ahead curvature, wheels on the road). A policy given only
that cannot see where the car sits across the road, nor the bends beyond the next one.
:func:`driving_state` adds what a driver reads off the road: the signed offset from the centre
line, the road's turn at several look-aheads, the velocity along and across the track, and the
front wheels' steering angle. Each is divided by a fixed scale (:data:`DRIVING_SCALES`) so that
a car on the road has inputs of about unit range.

The track is gymnasium's: ``env.unwrapped.track`` is the centre line, one point per tile, as
(alpha, beta, x, y), with the road ``TRACK_WIDTH`` either side of it along (cos beta, sin beta)
and the direction of travel (-sin beta, cos beta), the car's forward direction convention; left of
travel is (-cos beta, -sin beta), where angles grow (counter-clockwise)."""

from __future__ import annotations

import math

import numpy as np

from thesis_rl.representation.carracing.env import _wrap

TRACK_HALF_WIDTH = 40 / 6.0
"""half the road's width in world units (gymnasium's ``TRACK_WIDTH = 40 / SCALE``)"""
LOOKAHEADS = (3, 6, 10, 15, 20)
"""tiles ahead at which the road's turn is read (a tile is about 3.5 world units: 10 m to 70 m)"""

DRIVING_SCALES: dict[str, float] = {
    "speed_along": 50.0,
    "speed_across": 10.0,
    "angular_velocity": 5.0,
    "heading_error": math.pi / 2,
    "lateral_offset": TRACK_HALF_WIDTH,
    **{f"turn_{k}": math.pi / 2 for k in LOOKAHEADS},
    "steering": 0.5,
    "wheels_on_road": 4.0,
}
"""the variables of :func:`driving_state` and the scales they are divided by (ours: about unit
range on the road; ``lateral_offset`` is +-1 at the road's edges, ``steering`` in radians of the
front wheels, whose lock is about 0.4)"""


def driving_state(env) -> dict[str, float]:
    """The driving variables of the current frame, read from the Box2D simulation (unscaled).

    - ``speed_along``, ``speed_across``: the hull's velocity along the track's direction at the
      nearest tile and across it (positive to the left of travel, as every signed variable here:
      a car steered left has positive heading error, angular velocity and steering);
    - ``angular_velocity``: of the hull, rad/s;
    - ``heading_error``: the car's heading minus the track's, wrapped to [-pi, pi);
    - ``lateral_offset``: the signed distance of the hull from the centre line (positive to the
      left of travel), in world units;
    - ``turn_<k>``: the road's signed turn (rad) from the nearest tile to ``k`` tiles further,
      for each ``k`` of :data:`LOOKAHEADS`;
    - ``steering``: the front wheels' angle (rad; positive to the left), which lags the steering
      command;
    - ``wheels_on_road``: wheels touching a road tile (0..4)."""
    car = env.unwrapped
    if getattr(car, "car", None) is None:
        raise RuntimeError("driving_state needs a CarRacing env that has been reset")
    hull = car.car.hull
    track = np.asarray(car.track)  # (N, 4): alpha, beta, x, y
    pos = np.array(hull.position)
    i = int(np.argmin(np.sum((track[:, 2:4] - pos) ** 2, axis=1)))
    beta = track[i, 1]
    across = np.array([-math.cos(beta), -math.sin(beta)])  # to the left of travel
    along = np.array([-math.sin(beta), math.cos(beta)])
    vel = np.array(hull.linearVelocity)
    state = {
        "speed_along": float(vel @ along),
        "speed_across": float(vel @ across),
        "angular_velocity": float(hull.angularVelocity),
        "heading_error": float(_wrap(hull.angle - beta)),
        "lateral_offset": float((pos - track[i, 2:4]) @ across),
    }
    for k in LOOKAHEADS:
        state[f"turn_{k}"] = float(_wrap(track[(i + k) % len(track), 1] - beta))
    state["steering"] = float(car.car.wheels[0].joint.angle)
    state["wheels_on_road"] = float(sum(len(w.tiles) > 0 for w in car.car.wheels))
    return state


def scaled_driving_state(env) -> np.ndarray:
    """:func:`driving_state` divided by :data:`DRIVING_SCALES`: a float32 vector in their
    order."""
    s = driving_state(env)
    return np.array([s[k] / v for k, v in DRIVING_SCALES.items()], np.float32)
