"""CarRacing (§4.3, Table 4.1): render skipping is exact, frame preprocessing, ground truth, shards
that survive a kill."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from thesis_rl.core.seeding import limit_threads
from thesis_rl.representation import carracing as cr
from thesis_rl.representation.carracing import (
    ActionRepeat,
    CarRacingConfig,
    RandomPolicy,
    ShardError,
    car_state,
    collect,
    gym,
    load_rollouts,
    load_shard,
    make_env,
    preprocess,
    shard_path,
    to_model_input,
)


def _run_both(seed, actions, max_episode_steps=1000, before_steps=None):
    """Step gymnasium's env (plain repeat 8) and the render-skipping env with the same seed and
    actions."""
    ref = ActionRepeat(gym.make("CarRacing-v3", max_episode_steps=max_episode_steps), 8)
    fast = make_env(CarRacingConfig(max_episode_steps=max_episode_steps))
    out = {"ref": [], "fast": []}
    for name, env in (("ref", ref), ("fast", fast)):
        obs, _ = env.reset(seed=seed)
        if before_steps is not None:
            before_steps(env)
        out[name].append((obs, 0.0, False, False))
        for a in actions:
            obs, r, term, trunc, info = env.step(a)
            out[name].append((obs, r, term, trunc))
            if term or trunc:
                break
        env.close()
    return out["ref"], out["fast"]


def _assert_identical(ref, fast):
    assert len(ref) == len(fast)
    for t, ((o1, r1, te1, tr1), (o2, r2, te2, tr2)) in enumerate(zip(ref, fast)):
        assert o2 is not None and o2.dtype == np.uint8 and o2.shape == (96, 96, 3), t
        np.testing.assert_array_equal(o1, o2, err_msg=f"frame of decision {t}")
        assert r1 == r2 and te1 == te2 and tr1 == tr2, (t, r1, r2, te1, te2, tr1, tr2)


def test_render_skip_is_identical_to_gymnasium_over_an_episode_that_is_truncated_mid_repeat():
    # 60 decisions of 8 frames, then the time limit cuts the 61st decision after its 3rd frame,
    # so the last frame is one whose drawing was skipped and is drawn afterwards
    actions = RandomPolicy().actions(70, np.random.default_rng(5))
    ref, fast = _run_both(seed=3, actions=actions, max_episode_steps=8 * 60 + 3)
    assert len(ref) == 62 and ref[-1][3] and not ref[-1][2]  # reset frame + 61 decisions, truncated
    _assert_identical(ref, fast)
    assert sum(r for _, r, _, _ in ref) != 0.0


def _move_car_off_the_playfield(env):
    """Translate every body of the car beyond the game-over boundary (the same in both envs)."""
    car = env.unwrapped.car
    dx = 2000 / 6.0 + 1.0 - car.hull.position[0]  # PLAYFIELD + 1
    for body in [car.hull, *car.wheels]:
        body.position = (body.position[0] + dx, body.position[1])


def test_render_skip_is_identical_when_the_car_leaves_the_playfield():
    actions = RandomPolicy().actions(5, np.random.default_rng(0))
    ref, fast = _run_both(seed=11, actions=actions, before_steps=_move_car_off_the_playfield)
    assert (
        len(ref) == 2 and ref[-1][2] and ref[-1][1] == -100
    )  # terminated on the first frame, -100 (§4.3)
    _assert_identical(ref, fast)


def test_render_skip_env_spec_and_bad_actions():
    env = make_env()
    assert "TimeLimit" in str(env) and env.spec.max_episode_steps == 1000 and env.repeat == 8
    assert isinstance(env.unwrapped, cr.RenderSkipCarRacing)
    env.close()
    with pytest.raises(TypeError, match="RenderSkipCarRacing"):
        cr.RenderSkipActionRepeat(gym.make("CarRacing-v3"))
    np.testing.assert_array_equal(cr.check_action([0.5, 1, 0]), np.float32([0.5, 1, 0]))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        cr.check_action([0.0, 1.0])
    with pytest.raises(ValueError, match="outside the bounds"):
        cr.check_action([0.0, -0.5, 0.0])
    with pytest.raises(ValueError, match="action_repeat"):
        CarRacingConfig(action_repeat=0)
    with pytest.raises(ValueError, match="indicator"):
        CarRacingConfig(indicator="blur")


# ----------------------------------------------------------------------------- frames
def test_preprocess_shape_dtype_range_and_the_area_average():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(2, 5, 96, 96, 3), dtype=np.uint8)
    out = preprocess(frames)
    assert out.shape == (2, 5, 64, 64, 3) and out.dtype == np.uint8
    const = np.full((96, 96, 3), 200, np.uint8)
    const[84:] = 0
    np.testing.assert_array_equal(preprocess(const)[:56], 200)  # a constant image stays constant
    # 3 input pixels -> 2 output pixels: out0 = (2 in0 + in1) / 3 in each direction
    img = np.zeros((96, 96, 3), np.uint8)
    img[0, 0] = 90
    assert preprocess(img)[0, 0, 0] == round(90 * (2 / 3) ** 2)
    x = to_model_input(out[0])
    assert x.shape == (5, 3, 64, 64) and x.dtype == np.float32 and 0.0 <= x.min() and x.max() <= 1.0
    np.testing.assert_allclose(x[:, 1], out[0][..., 1] / 255.0)


def test_indicator_bar_is_masked_or_cropped():
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, size=(96, 96, 3), dtype=np.uint8)
    b = a.copy()
    b[84:] = rng.integers(0, 256, size=(12, 96, 3), dtype=np.uint8)  # a different indicator bar
    for mode in ("mask", "crop"):
        np.testing.assert_array_equal(preprocess(a, indicator=mode), preprocess(b, indicator=mode))
    masked = preprocess(a, indicator="mask")
    assert (masked[56:] == 0).all() and (
        masked[55] > 0
    ).any()  # rows 84..95 of 96 -> rows 56..63 of 64
    cropped = preprocess(a, indicator="crop")
    assert cropped.shape == (64, 64, 3) and (cropped[56:] > 0).any()
    # the real bar: the bottom 12 rows of an env frame are the black band, the row above is
    # track/grass
    env = make_env()
    obs, _ = env.reset(seed=0)
    env.close()
    assert obs[84:].mean() < 30 and obs[83].mean() > 80


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((96, 96), np.uint8), "RGB"),
        (np.zeros((64, 64, 3), np.uint8), "RGB"),
        (np.zeros((96, 96, 3), np.float32), "uint8"),
    ],
)
def test_preprocess_rejects_wrong_input(bad, match):
    with pytest.raises(ValueError, match=match):
        preprocess(bad)
    with pytest.raises(ValueError):
        to_model_input(np.zeros((64, 64, 3), np.uint8))


# -------------------------------------------------------------------------- ground truth and policy
def test_car_state_at_rest_and_driving_forward():
    env = make_env()
    env.reset(seed=2)
    s0 = car_state(env)
    assert s0["speed"] == pytest.approx(0.0, abs=1e-3) and abs(s0["heading_error"]) < 0.05
    assert s0["wheels_on_road"] == 4
    for _ in range(6):
        env.step(np.float32([0.0, 1.0, 0.0]))
    s1 = car_state(env)
    env.close()
    assert s1["speed"] > 5.0 and s1["wheels_on_road"] == 4 and abs(s1["heading_error"]) < 0.2
    assert set(s1) == set(cr.STATE_NAMES)
    with pytest.raises(RuntimeError, match="reset"):
        car_state(make_env())


def test_random_policies_are_seeded_and_within_bounds():
    for kind in ("smoothed", "uniform"):
        p = RandomPolicy(kind=kind)
        a = p.actions(500, np.random.default_rng(0))
        np.testing.assert_array_equal(a, p.actions(500, np.random.default_rng(0)))
        assert a.shape == (500, 3) and a.dtype == np.float32
        assert (a >= cr.ACTION_LOW).all() and (a <= cr.ACTION_HIGH).all()
    s = RandomPolicy().actions(2000, np.random.default_rng(1))
    assert np.corrcoef(s[1:, 0], s[:-1, 0])[0, 1] > 0.6  # smoothed steering
    u = RandomPolicy(kind="uniform").actions(2000, np.random.default_rng(1))
    assert abs(np.corrcoef(u[1:, 0], u[:-1, 0])[0, 1]) < 0.1  # uniform steering is independent
    np.testing.assert_allclose(
        s[:, 1:].mean(axis=0), 0.5, atol=0.03
    )  # gas and brake uniform in both
    with pytest.raises(ValueError, match="kind"):
        RandomPolicy(kind="greedy")


# ----------------------------------------------------------------------------- shards
def test_shards_roundtrip_and_workers_do_not_change_them(tmp_path):
    s1 = collect(2, tmp_path / "a", workers=1, max_decisions=2, progress=False)
    s2 = collect(2, tmp_path / "b", workers=2, max_decisions=2, progress=False)
    assert s1["collected"] == 2 and s2["collected"] == 2
    for i in range(2):
        a, b = load_shard(shard_path(tmp_path / "a", i)), load_shard(shard_path(tmp_path / "b", i))
        assert a["frames"].shape == (3, 64, 64, 3) and a["frames"].dtype == np.uint8
        assert (
            a["actions"].shape == (2, 3) and a["rewards"].shape == (2,) and a["speed"].shape == (3,)
        )
        assert a["meta"]["seed"] == i and a["meta"]["config"]["action_repeat"] == 8
        for k in a:
            if k != "meta":
                np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert collect(2, tmp_path / "a", workers=1, max_decisions=2, progress=False)["skipped"] == 2
    assert len(load_rollouts(tmp_path / "a")) == 2


_KILLER = """
import os, signal, sys
from thesis_rl.representation import carracing
from thesis_rl.core import results
real_fsync, calls = os.fsync, [0]
def fsync_then_die(fd):
    calls[0] += 1
    if calls[0] == 2:  # the second shard: its bytes are in the temporary file, not yet renamed
        os.kill(os.getpid(), signal.SIGKILL)
    real_fsync(fd)
results.os.fsync = fsync_then_die
carracing.collect(3, sys.argv[1], workers=1, max_decisions=2, progress=False)
"""


def test_a_shard_killed_mid_write_is_never_half_written_and_resume_completes(tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(_KILLER), str(out)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        timeout=120,
    )
    assert proc.returncode == -9, proc.stderr
    assert shard_path(out, 0).exists() and not shard_path(out, 1).exists()
    assert (
        len(list(out.glob(".rollout_00001.npz.*.tmp"))) == 1
    )  # the half-finished write, under a temporary name
    load_shard(shard_path(out, 0))
    summary = collect(3, out, workers=1, max_decisions=2, progress=False)
    assert summary["skipped"] == 1 and summary["collected"] == 2 and not list(out.glob(".*.tmp"))
    clean = tmp_path / "clean"
    collect(3, clean, workers=1, max_decisions=2, progress=False)
    for i in range(3):
        a, b = load_shard(shard_path(out, i)), load_shard(shard_path(clean, i))
        for k in ("frames", "actions", "rewards", *cr.STATE_NAMES):
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"shard {i} {k}")


def test_a_corrupt_shard_is_a_clear_error_and_is_collected_again(tmp_path):
    collect(1, tmp_path, workers=1, max_decisions=1, progress=False)
    p = shard_path(tmp_path, 0)
    good = p.read_bytes()
    p.write_bytes(good[: len(good) // 2])  # e.g. an interrupted copy
    with pytest.raises(ShardError, match="truncated or corrupt"):
        load_shard(p)
    assert collect(1, tmp_path, workers=1, max_decisions=1, progress=False)["collected"] == 1
    assert (tmp_path / "rollout_00000.npz.corrupt").exists()  # kept aside, not lost
    np.testing.assert_array_equal(
        load_shard(p)["frames"], np.load(__import__("io").BytesIO(good))["frames"]
    )


def test_bad_paths_and_arguments_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such rollout folder"):
        load_rollouts(tmp_path / "nowhere")
    with pytest.raises(ShardError, match="no such rollout shard"):
        load_shard(tmp_path / "rollout_00007.npz")
    with pytest.raises(ShardError, match="no rollout shards"):
        load_rollouts(tmp_path)
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError, match="not a folder"):
        collect(1, tmp_path / "file", progress=False)
    with pytest.raises(ValueError, match="rollouts"):
        collect(0, tmp_path / "x", progress=False)


def test_limit_threads_sets_blas_and_torch_to_one_thread_in_a_fresh_process():
    code = (
        "import threadpoolctl, torch, numpy; "
        "from thesis_rl.core.seeding import limit_threads; limit_threads(1); "
        "print(sorted({d['num_threads'] for d in threadpoolctl.threadpool_info()}), "
        "torch.get_num_threads())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["[1]", "1"]
    with pytest.raises(ValueError, match="threads must be >= 1"):
        limit_threads(0)


@pytest.mark.parametrize("indicator", ["mask", "crop"])
@pytest.mark.parametrize("size", [64, 32])
def test_preprocess_gives_the_pixels_of_the_einsum_it_replaced(indicator, size):
    """The resize is two tensordots in the order einsum's optimised path takes: the frames the
    stored rollouts and runs were made with, pixel for pixel (a resumed run sees the same codes)."""
    from thesis_rl.representation.carracing.env import FRAME_SIZE, INDICATOR_ROWS, _area_matrix

    frames = np.random.default_rng(size).integers(0, 256, (50, 96, 96, 3), dtype=np.uint8)
    x = frames.astype(np.float32)
    if indicator == "mask":
        x[..., FRAME_SIZE - INDICATOR_ROWS :, :, :] = 0.0
    else:
        x = x[..., : FRAME_SIZE - INDICATOR_ROWS, :, :]
    rows, cols = _area_matrix(x.shape[-3], size), _area_matrix(x.shape[-2], size)
    y = np.einsum("sh,...hwc,tw->...stc", rows, x, cols, optimize=True)
    want = np.clip(np.rint(y), 0, 255).astype(np.uint8)
    got = cr.preprocess(frames, size, indicator)
    assert got.shape == (50, size, size, 3) and np.array_equal(got, want)
    assert np.array_equal(cr.preprocess(frames[7], size, indicator), want[7])  # one frame alike
