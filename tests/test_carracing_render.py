"""The culled renderer of CarRacing's state frames draws gymnasium's frames bit for bit (random and
scripted driving, tile recolouring, the first second's zoom, the indicator bar, every episode end),
the check can fail, and an env without frames draws none."""

import dataclasses

import numpy as np
import pygame
import pytest
from gymnasium.envs.box2d import car_racing as gcr

from thesis_rl.representation import carracing as cr
from thesis_rl.representation.carracing import CarRacingConfig, make_env, render
from thesis_rl.representation.carracing.identity import TrackFollower, compare_episode

SHORT = 8 * 12 + 3  # 12 decisions, then the time limit cuts the 13th after its 3rd frame


def test_screen_coordinates_are_gymnasiums_floats_at_any_angle():
    rng = np.random.default_rng(0)
    world = rng.uniform(-340, 340, size=(4, 50, 2))  # (K, N, 2)
    angles = [0.0, np.pi / 2, -np.pi / 2, np.pi, 2 * np.pi, -3 * np.pi, 1e-9]
    angles += list(rng.uniform(-20, 20, size=20))
    for angle in angles:
        zoom, t = float(rng.uniform(0.5, 17)), (float(rng.normal(500, 900)), 200.0)
        got = render.screen_coordinates(world, zoom, t, float(angle))
        for k, i in np.ndindex(4, 50):
            v = pygame.math.Vector2(tuple(world[k, i])).rotate_rad(float(angle))
            assert tuple(got[k, i]) == (v[0] * zoom + t[0], v[1] * zoom + t[1]), (angle, k, i)


def test_the_vertices_are_gymnasiums_grass_and_road_in_drawing_order():
    env = make_env()
    env.reset(seed=1)
    car = env.unwrapped
    v = render.polygon_vertices(car)  # (4, N, 2)
    assert v.shape == (4, 400 + len(car.road_poly), 2)
    g = gcr.GRASS_DIM  # gymnasium's loop in CarRacing._render_road, as it is written there
    grass = [
        [
            (g * x + g, g * y + 0),
            (g * x + 0, g * y + 0),
            (g * x + 0, g * y + g),
            (g * x + g, g * y + g),
        ]
        for x in range(-20, 20, 2)
        for y in range(-20, 20, 2)
    ]
    assert v[:, :400].transpose(1, 0, 2).tolist() == [[list(p) for p in q] for q in grass]
    np.testing.assert_array_equal(v[:, 400], car.road_poly[0][0])
    np.testing.assert_array_equal(v[:, -1], car.road_poly[-1][0])
    env.close()


def test_field_covers_canvas_only_when_the_canvas_is_well_inside():
    def square(half, cx=500.0, cy=400.0):
        corners = [(1, 1), (1, -1), (-1, -1), (-1, 1)]
        return np.array([(cx + sx * half, cy + sy * half) for sx, sy in corners])

    assert render.field_covers_canvas(square(5000))
    assert render.field_covers_canvas(square(5000)[::-1])  # either orientation
    assert not render.field_covers_canvas(square(300))  # the field while zooming in
    assert not render.field_covers_canvas(square(5000, cx=5002.0))  # an edge 2 px inside
    assert not render.field_covers_canvas(square(40000))  # beyond 16-bit coordinates


def test_the_pygame_facts_the_renderer_rests_on():
    # 1. smoothscale shrinks rows first, each on its own: the scene's rows shrunk unflipped and
    #    flipped at 96 wide, the band's rows shrunk apart, then the columns, is the one-call
    #    shrink of the flipped canvas, bit for bit (render._finish)
    rng, band = np.random.default_rng(1), render.BAND
    canvas = pygame.Surface((1000, 800))
    for _ in range(3):
        pygame.surfarray.pixels3d(canvas)[:] = rng.integers(0, 256, (1000, 800, 3), np.uint8)
        flipped = pygame.transform.flip(canvas, False, True)
        one = pygame.transform.smoothscale(flipped, (96, 96))
        rows = pygame.Surface((96, 800))
        scene = pygame.transform.smoothscale(
            canvas.subsurface((0, band, 1000, 800 - band)), (96, 800 - band)
        )
        rows.blit(pygame.transform.flip(scene, False, True), (0, 0))
        bar = flipped.subsurface((0, 800 - band, 1000, band))
        rows.blit(pygame.transform.smoothscale(bar, (96, band)), (0, 800 - band))
        two = pygame.transform.smoothscale(rows, (96, 96))
        np.testing.assert_array_equal(pygame.surfarray.array3d(one), pygame.surfarray.array3d(two))
    # 2. the indicators' first polygon paints every pixel of the band's rows and nothing above
    canvas.fill((255, 255, 255))
    h = 800 / 40.0
    pygame.draw.polygon(
        canvas,
        color=(0, 0, 0),
        points=[(1000, 800), (1000, 800 - 5 * h)]
        + [
            (0, 800 - 5 * h),
            (0, 800),
        ],
    )
    pixels = pygame.surfarray.array3d(canvas)  # (W, H, 3)
    assert (
        not pixels[:, 800 - render.BAND :].any() and (pixels[:, : 800 - render.BAND] == 255).all()
    )


@pytest.mark.parametrize("policy, seed", [("random", 3), ("follow", 4)])
def test_culled_frames_are_gymnasiums_bit_for_bit(policy, seed):
    r = compare_episode(seed, policy, max_episode_steps=SHORT)
    assert r["identical"], r["mismatches"]
    assert r["decisions"] == 13 and r["end"] == "truncated"  # cut mid-repeat
    assert r["frames_compared"] == SHORT + 1 and r["decision_frames_compared"] == 2 * 14
    assert r["zoom_frames"] >= 49  # the first second, frame by frame
    assert r["tiles_recoloured"] > 0
    if policy == "follow":
        assert r["tiles_visited"] >= 10 and r["return"] > 20


def _off_the_playfield(env):
    car = env.unwrapped.car
    dx = gcr.PLAYFIELD + 1.0 - car.hull.position[0]
    for body in [car.hull, *car.wheels]:
        body.position = (body.position[0] + dx, body.position[1])


def _lap_done(env):
    env.unwrapped.tile_visited_count = len(env.unwrapped.track)


@pytest.mark.parametrize("before, end", [(_off_the_playfield, "off_playfield"), (_lap_done, "lap")])
def test_culled_frames_are_identical_at_the_episode_ends(before, end):
    r = compare_episode(7, "random", before_steps=before)
    assert r["identical"], r["mismatches"]
    assert r["end"] == end and r["decisions"] == 1 and r["frames_compared"] == 2


def test_culled_frames_are_identical_when_an_indicator_rises_above_the_band(monkeypatch):
    paths = []
    in_band = render.indicators_stay_in_band

    def recorded(env):
        paths.append(in_band(env))
        return paths[-1]

    monkeypatch.setattr(render, "indicators_stay_in_band", recorded)

    def spin_the_wheels(env):  # ABS bars of 0.01 * 800 = 8 band heights
        for wheel in env.unwrapped.car.wheels:
            wheel.omega = 800.0

    r = compare_episode(2, "random", max_decisions=4, before_steps=spin_the_wheels)
    assert r["identical"], r["mismatches"]
    assert False in paths and True in paths  # both ways of finishing a frame were drawn


def test_the_check_fails_on_stale_tile_colours_and_on_a_wrong_cull(monkeypatch):
    seen: dict = {}

    def stale(env, j):  # the bug to avoid: colours cached when first seen
        return seen.setdefault((id(env), j), [int(c) for c in env.road_poly[j][1]])

    monkeypatch.setattr(render, "road_colour", stale)
    r = compare_episode(4, "follow", max_episode_steps=SHORT)
    assert not r["identical"] and {m["env"] for m in r["mismatches"]} <= {"every_frame", "culled"}
    monkeypatch.undo()
    monkeypatch.setattr(render, "CULL_MARGIN", -150.0)  # drops polygons that reach the canvas
    r = compare_episode(4, "random", max_decisions=2)
    assert not r["identical"] and r["mismatches"][0]["decision"] == 0  # already the reset frame


def test_an_env_without_frames_draws_none_and_steps_alike():
    actions = cr.RandomPolicy().actions(10, np.random.default_rng(0))
    for render_skip in (True, False):
        cfg = CarRacingConfig(max_episode_steps=8 * 9 + 5, render_skip=render_skip)
        blind, seeing = make_env(dataclasses.replace(cfg, frames=False)), make_env(cfg)
        obs, _ = blind.reset(seed=2)
        seeing.reset(seed=2)
        assert obs is cr.BLANK_FRAME
        for a in actions:
            got, want = blind.step(a), seeing.step(a)
            assert got[0] is cr.BLANK_FRAME and got[1:4] == want[1:4]
            if got[2] or got[3]:
                break
        assert got[3] and blind.unwrapped.surf is None  # truncated, and nothing was ever drawn
        blind.close()
        seeing.close()
    assert not cr.BLANK_FRAME.any() and cr.BLANK_FRAME.shape == (96, 96, 3)
    with pytest.raises(ValueError, match="read-only"):
        cr.BLANK_FRAME[0, 0, 0] = 1


def test_renderer_choice_and_todays_paths_stay_available():
    assert CarRacingConfig().renderer == "culled" and CarRacingConfig().frames
    with pytest.raises(ValueError, match="renderer"):
        CarRacingConfig(renderer="opengl")
    env = make_env(CarRacingConfig(renderer="gymnasium"))
    assert (
        isinstance(env.unwrapped, cr.RenderSkipCarRacing) and env.unwrapped.renderer == "gymnasium"
    )
    env.close()
    plain = make_env(CarRacingConfig(render_skip=False, renderer="gymnasium"))
    assert type(plain.unwrapped) is gcr.CarRacing and isinstance(plain, cr.ActionRepeat)
    plain.close()
    with pytest.raises(ValueError, match="policy"):
        compare_episode(0, "greedy")
    assert TrackFollower().act.__doc__
