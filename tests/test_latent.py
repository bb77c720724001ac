"""PPO on CarRacing codes (§4.3.2, Table 4.1): frozen encoders, the stacked-code observation, runs
per arm, frames for training the models (§4.3.1)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from thesis_rl.core.results import RunFileError, load_checkpoint, project_root, save_checkpoint
from thesis_rl.core.scale import replace_fields
from thesis_rl.representation import carracing as cr
from thesis_rl.representation import generative as gen
from thesis_rl.representation import latent as L
from thesis_rl.repro import latent_runs
from thesis_rl.repro.settings import LATENT_ARMS
from thesis_rl.rl import ppo

torch.set_num_threads(1)
TINY_ENV = cr.CarRacingConfig(max_episode_steps=16)  # 2 decisions per episode


def small(arm: str, **fields) -> L.LatentRLConfig:
    """A small run of ``arm``: 16 decisions, horizon 8, minibatch 4, with ``fields`` replaced
    (dotted names for the nested configs: ``ppo__update_epochs`` is ``ppo.update_epochs``)."""
    base = {"ppo.total_steps": 16, "ppo.horizon": 8, "ppo.minibatch_size": 4}
    dotted = {k.replace("__", "."): v for k, v in fields.items()}
    return replace_fields(L.LatentRLConfig(arm=arm), {**base, **dotted})


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    """Three tiny random-policy rollouts (3 frames each) in a folder."""
    out = tmp_path_factory.mktemp("rollouts")
    cr.collect(3, out, workers=1, max_decisions=2, progress=False)
    return out


def _stored_model(stem, **cfg):
    images = np.random.default_rng(0).random((4, cfg.get("channels", 1), 64, 64), dtype=np.float32)
    res = gen.train(gen.GenerativeConfig(total_steps=0, **cfg), images, seed=0)
    gen.save_trained(res, stem, seed=0, scale="smoke", command="test")
    return res.model


def test_load_encoder_codes_frames_and_refuses_wrong_models(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        L.load_encoder(tmp_path / "nothing")
    _stored_model(tmp_path / "dsprites", channels=1, latent_dim=16)
    with pytest.raises(ValueError, match="3-channel"):
        L.load_encoder(tmp_path / "dsprites")
    _stored_model(tmp_path / "z10", channels=3, latent_dim=10)
    with pytest.raises(ValueError, match="latent size 10, expected 16"):
        L.load_encoder(tmp_path / "z10")
    m = _stored_model(tmp_path / "ok", channels=3, latent_dim=16, likelihood="gaussian")
    enc = L.load_encoder(tmp_path / "ok")
    frames = np.random.default_rng(1).integers(0, 256, (5, 64, 64, 3), dtype=np.uint8)
    z = enc.encode_frames(frames)
    assert z.shape == (5, 16) and z.dtype == np.float32 and enc.dim == 16
    np.testing.assert_allclose(
        z, gen.encode(m.encoder, cr.to_model_input(frames)), atol=5e-2
    )  # float16 storage
    np.testing.assert_allclose(
        enc.encode(frames[2]), z[2], atol=1e-6
    )  # one frame vs a batch: rounding only
    with pytest.raises(ValueError, match=r"\(N, 64, 64, 3\)"):
        enc.encode_frames(frames[:, :32])
    state = load_checkpoint(tmp_path / "ok.pt")  # weights of another shape under the same config
    state["encoder"]["head.3.weight"] = torch.zeros(10, 256)
    save_checkpoint(tmp_path / "ok.pt", state)
    with pytest.raises(ValueError, match="do not fit"):
        L.load_encoder(tmp_path / "ok")


def test_random_encoder_is_seeded_and_leaves_the_global_rng_alone():
    frames = np.random.default_rng(2).integers(0, 256, (3, 64, 64, 3), dtype=np.uint8)
    before = torch.get_rng_state()
    a, b, c = (L.random_encoder(s).encode_frames(frames) for s in (0, 0, 1))
    assert torch.equal(before, torch.get_rng_state())
    np.testing.assert_array_equal(a, b)
    assert a.shape == (3, 16) and not np.allclose(a, c)
    assert not np.allclose(a[0], a[1])  # a function of the frame
    frames = np.random.default_rng(3).integers(0, 256, (20, 64, 64, 3), dtype=np.uint8)
    std = L.random_encoder(0).standardised(frames)
    z = std.encode_frames(frames)
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-4)
    np.testing.assert_allclose(z.std(0), 1, rtol=1e-3)
    np.testing.assert_allclose(
        std.standardised(frames).encode_frames(frames), z, atol=1e-4
    )  # idempotent
    with pytest.raises(ValueError, match="at least 2 frames"):
        std.standardised(frames[:1])


class CountingEncoder:
    """Code of the i-th call: (i, -i)."""

    dim = 2
    name = "counting"

    def __init__(self):
        self.calls, self.frames = 0, []

    def encode(self, frame, env):
        self.frames.append(frame)
        z = np.array([self.calls, -self.calls], np.float32)
        self.calls += 1
        return z


def test_wrapper_stacks_the_last_four_codes_oldest_first():
    enc = CountingEncoder()
    env = L.make_latent_env(enc, TINY_ENV)
    assert env.observation_space.shape == (8,) and env.action_space.shape == (3,)
    np.testing.assert_array_equal(env.action_space.low, [-1, 0, 0])
    np.testing.assert_array_equal(env.action_space.high, [1, 1, 1])
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, [0, 0] * 4)  # the first code repeated
    assert info["frame"].shape == (64, 64, 3) and info["frame"].dtype == np.uint8
    obs, _, _, _, _ = env.step(np.array([0, 0.5, 0], np.float32))
    np.testing.assert_array_equal(obs, [0, 0, 0, 0, 0, 0, 1, -1])
    obs, _, term, trunc, info = env.step(np.array([0, 0.5, 0], np.float32))
    np.testing.assert_array_equal(obs, [0, 0, 0, 0, 1, -1, 2, -2])
    assert trunc and not term  # 16 frames = 2 decisions of 8
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert all(f.shape == (64, 64, 3) and f.dtype == np.uint8 for f in enc.frames)
    assert np.all(
        enc.frames[-1][56:] == 0
    )  # the indicator bar is masked as in the models' training frames
    np.testing.assert_array_equal(info["frame"], enc.frames[-1])
    env.close()


def test_state_encoder_in_the_env_and_from_a_shard(shards):
    env = L.make_latent_env(L.StateEncoder(), TINY_ENV)
    obs, _ = env.reset(seed=0)
    s = cr.car_state(env)
    assert obs.shape == (4 * 5,)
    np.testing.assert_allclose(obs[-5:], [s[k] / v for k, v in L.STATE_SCALES.items()], rtol=1e-6)
    env.close()
    data = cr.load_rollouts(shards)[0]
    z = L.StateEncoder().encode_states(data)
    assert z.shape == (len(data["frames"]), 5)
    np.testing.assert_allclose(z[:, 0], data["speed"] / 50.0, rtol=1e-6)


def test_config_is_table_4_1_and_validates():
    cfg = L.LatentRLConfig()
    p = cfg.ppo
    assert (p.learning_rate, p.gamma, p.horizon, p.minibatch_size, p.clip_eps) == (
        1e-3,
        0.99,
        2000,
        128,
        0.1,
    )
    assert cfg.stack == 4 and cfg.latent_dim == 16 and cfg.env.action_repeat == 8
    assert cfg.env == cr.CarRacingConfig() and p.total_steps == 400_000  # decisions
    assert cfg.ppo_for_arm().env_id == "CarRacing-v3/vaegan"  # names the run, as before
    with pytest.raises(ValueError, match="arm"):
        L.LatentRLConfig(arm="pixels")
    with pytest.raises(ValueError, match="total_steps"):
        small("vae", ppo__total_steps=4)  # fewer decisions than one horizon
    with pytest.raises(ValueError, match="LatentRLConfig.ppo must be a PPOConfig"):
        L.LatentRLConfig(ppo=cr.CarRacingConfig())
    with pytest.raises(ValueError, match="unknown field"):
        replace_fields(L.LatentRLConfig(), {"decisions": 100})  # the flat name is gone


def test_a_flat_stored_config_maps_to_the_composed_form():
    """The Fig. 4.9 runs stored before composition hold flat configs (``FLAT_FIELDS``)."""
    flat = {
        "action_repeat": 8,
        "arm": "vae",
        "calibration_decisions": 100,
        "checkpoint_every": 5,
        "clip_eps": 0.1,
        "decisions": 100_000,
        "gae_lambda": 0.98,
        "gamma": 0.99,
        "hidden_size": 100,
        "horizon": 2000,
        "latent_dim": 16,
        "learning_rate": 0.001,
        "max_episode_steps": 1000,
        "minibatch_size": 128,
        "stack": 4,
        "update_epochs": 10,
    }
    cfg = latent_runs.config_from_dict(flat)
    assert cfg == replace_fields(L.LatentRLConfig(arm="vae"), {"ppo.total_steps": 100_000})
    assert latent_runs.config_from_dict(dataclasses.asdict(cfg)) == cfg  # the composed form
    changed = latent_runs.from_flat({**flat, "horizon": 1000, "max_episode_steps": 64, "stack": 2})
    assert (changed.ppo.horizon, changed.env.max_episode_steps, changed.stack) == (1000, 64, 2)
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['entropy'\]"):
        latent_runs.config_from_dict({**flat, "entropy": 0.0})
    with pytest.raises(ValueError, match="not a saved LatentRLConfig"):
        latent_runs.config_from_dict({**dataclasses.asdict(cfg), "ppo": {"decisions": 1}})


def test_the_stored_fig_4_9_runs_count_as_the_registry_s_book_config():
    from thesis_rl.repro.settings import setting

    expected = {a: setting(f"carracing_ppo/{a}", "book") for a in LATENT_ARMS}
    runs = latent_runs.load_arm_runs(
        project_root() / "data" / "carracing_ppo",
        LATENT_ARMS,
        (0, 1, 2),
        scale="book",
        cfg=expected,
    )
    assert {a: sorted(r) for a, r in runs.items()} == {a: [0, 1, 2] for a in LATENT_ARMS}
    for a in LATENT_ARMS:  # flat on disk, the registry's composed config once read
        assert "decisions" in runs[a][0].meta["config"]
        assert latent_runs.stored_config(runs[a][0]) == expected[a]


def test_the_hyperparameter_table_cites_table_4_1_for_each_value():
    cfg = L.LatentRLConfig()
    names = ("ppo.total_steps", "ppo.horizon", "stack", "env.action_repeat")
    table = latent_runs.hyperparameter_table(cfg, names)
    assert list(table.index) == list(names)
    assert list(table["value"]) == [400_000, 2000, 4, 8]
    assert table.loc["ppo.horizon", "description"].startswith("decisions collected")
    assert '"Image stacking"' in table.loc["stack", "description"]
    assert set(latent_runs.FLAT_FIELDS.values()) == set(
        L.TABLE41_SOURCES
    )  # every composed value cited
    with pytest.raises(ValueError, match="no documented field 'ppo.adam_eps'"):
        latent_runs.hyperparameter_table(cfg, ("ppo.adam_eps",))


def test_ppo_env_fn_is_checked_like_a_gym_id():
    import gymnasium as gym

    with pytest.raises(ValueError, match="continuous Box action space"):
        ppo.train(
            ppo.PPOConfig(env_id="cartpole-here", total_steps=8, horizon=8, minibatch_size=4),
            0,
            env_fn=lambda: gym.make("CartPole-v1"),
            scale="smoke",
        )


def test_run_arm_trains_two_updates_stores_episodes_and_skips_a_finished_run(tmp_path, monkeypatch):
    cfg = small(
        "random",
        ppo__update_epochs=1,
        env__max_episode_steps=32,
        ppo__hidden_size=8,
        calibration_decisions=2,
    )
    run = latent_runs.run_arm("random", 0, cfg, out=tmp_path, scale="smoke")
    assert run.path == latent_runs.run_path(tmp_path, "random", 0, "smoke")
    np.testing.assert_array_equal(run.table["end_step"], [4, 8, 12, 16])  # 4 decisions per episode
    assert np.all(run.table["length"] == 4) and np.all(np.isfinite(run.table["return"]))
    assert (
        run.meta["curve"]["update"] == [1, 2]
        and run.meta["encoder"] == "random (seed 0), standardised on 3 frames"
    )
    assert run.meta["config"]["arm"] == "random" and run.meta["seed"] == 0
    assert run.meta["resumed_at"] == [] and run.meta["exact_resume"] is True  # never interrupted
    assert latent_runs.resume_points(tmp_path) == {"random_smoke_s0": []}

    def must_not_train(*a, **k):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr(ppo, "train", must_not_train)
    again = latent_runs.run_arm("random", 0, cfg, out=tmp_path, scale="smoke")
    np.testing.assert_array_equal(again.table["return"], run.table["return"])
    with pytest.raises(RunFileError, match="another configuration"):
        latent_runs.run_arm(
            "random",
            0,
            small(
                "random",
                ppo__update_epochs=1,
                env__max_episode_steps=32,
                calibration_decisions=2,
            ),
            out=tmp_path,
            scale="smoke",
        )
    with pytest.raises(FileNotFoundError, match="train the model first"):
        latent_runs.run_arm(
            "vaegan",
            0,
            small("vaegan"),
            out=tmp_path,
            stems={"vaegan": tmp_path / "missing"},
            scale="smoke",
        )


def test_frame_dataset_holds_out_the_last_rollouts(shards):
    train, held = L.FrameDataset(shards, holdout=1), L.FrameDataset(shards, holdout=1, train=False)
    assert len(train) == 6 and len(held) == 3  # 3 frames per rollout
    assert [p.name for p in held.paths] == ["rollout_00002.npz"]
    x, _ = train.sample(5, np.random.default_rng(0))
    assert x.shape == (5, 3, 64, 64) and x.dtype == np.float32 and 0 <= x.min() and x.max() <= 1
    with pytest.raises(ValueError, match="holdout"):
        L.FrameDataset(shards, holdout=3)
    with pytest.raises(FileNotFoundError, match="no such rollout folder"):
        L.FrameDataset(shards / "nope")


def test_the_model_runner_stores_a_model_the_encoder_loads(shards, tmp_path):
    from thesis_rl.repro import runners

    out = tmp_path / "carracing_models" / "vaegan_smoke_s0.json"
    params = {"setting": "vaegan", "scale": "smoke", "rollouts": str(shards), "holdout": 1}
    runners.run_carracing_model(params, 0, out)
    stem = out.with_suffix("")
    assert stem.with_suffix(".pt").is_file() and not Path(f"{out}.ckpt").exists()
    cfg = load_checkpoint(stem.with_suffix(".pt"))["cfg"]
    # Table 4.1's model (3 channels, z = 16, Gaussian likelihood, learning rate 1e-4) at the
    # smoke minibatch
    assert (cfg["channels"], cfg["latent_dim"], cfg["likelihood"], cfg["learning_rate"]) == (
        3,
        16,
        "gaussian",
        1e-4,
    )
    assert cfg["minibatch_size"] == 8
    enc = L.load_encoder(stem)
    assert enc.encode_frames(cr.load_rollouts(shards)[0]["frames"]).shape == (3, 16)
    with pytest.raises(FileNotFoundError, match="no such rollout folder"):
        runners.run_carracing_model({**params, "rollouts": str(shards / "nope")}, 0, out)


def test_thesis_rl_run_carracing_ppo_runs_the_smoke_profile_of_the_state_arm(tmp_path):
    from thesis_rl.core.results import load_run
    from thesis_rl.repro import cli

    args = [
        "run",
        "carracing_ppo",
        "--variant",
        "state",
        "--seeds",
        "1",
        "--scale",
        "smoke",
        "--out-dir",
        str(tmp_path),
        "--workers",
        "1",
        "--quiet",
    ]
    assert cli.main(args) == 0
    run = load_run(tmp_path / "carracing_ppo" / "state_smoke_s1.json")
    assert len(run.table["return"]) == 4  # 32 decisions of 8-decision episodes (smoke budget)
    assert run.meta["scale"] == "smoke"
    assert run.meta["command"].startswith("thesis-rl run carracing_ppo --scale smoke --seeds 1")
    assert run.meta["config"]["ppo"]["total_steps"] == 32 and run.meta["encoder"] == "state"


def _fake_run(path, arm, seed, returns, cfg=None):
    from thesis_rl.core.results import save_run

    cfg = cfg or small(arm)
    n = len(returns)
    save_run(
        path,
        {"end_step": np.arange(1, n + 1) * 4, "return": returns, "length": np.full(n, 4)},
        config=cfg,
        seed=seed,
        scale="smoke",
        command="test",
    )
    return cfg


def test_arm_runs_are_read_back_as_fig_4_9_curves_and_scores(tmp_path):
    from thesis_rl.core.results import RunFileError

    cfg = _fake_run(
        latent_runs.run_path(tmp_path, "vae", 0, "smoke"), "vae", 0, [1.0, 2.0, 3.0, 4.0]
    )
    _fake_run(latent_runs.run_path(tmp_path, "vae", 1, "smoke"), "vae", 1, [0.0, 0.0, 6.0])
    (tmp_path / "vaegan_smoke_s0.json.ckpt").write_bytes(
        b"unfinished"
    )  # an interrupted run is not a run
    runs = latent_runs.load_arm_runs(
        tmp_path, ("vae", "vaegan"), (0, 1, 2), scale="smoke", cfg={"vae": cfg}
    )
    assert sorted(runs["vae"]) == [0, 1] and runs["vaegan"] == {}
    y = latent_runs.episode_returns([runs["vae"][0], runs["vae"][1]])
    np.testing.assert_array_equal(y, [[1, 2, 3], [0, 0, 6]])  # cut to the shortest run
    with pytest.raises(ValueError, match="episodes must be in"):
        latent_runs.episode_returns([runs["vae"][0]], episodes=5)
    np.testing.assert_allclose(latent_runs.moving_average(y, 2), [[1, 1.5, 2.5], [0, 0, 3]])
    np.testing.assert_allclose(
        latent_runs.final_returns([runs["vae"][0], runs["vae"][1]], last=2), [3.5, 3.0]
    )
    with pytest.raises(RunFileError, match="another configuration"):
        latent_runs.load_arm_runs(
            tmp_path, ("vae",), (0,), scale="smoke", cfg={"vae": L.LatentRLConfig(arm="vae")}
        )
    _fake_run(
        latent_runs.run_path(tmp_path, "random", 0, "smoke"), "state", 0, [1.0]
    )  # a file under another arm's name
    with pytest.raises(RunFileError, match="holds arm 'state'"):
        latent_runs.load_arm_runs(tmp_path, ("random",), (0,), scale="smoke")
    truncated = '{"format": "thesis-rl-run", "vers'
    latent_runs.run_path(tmp_path, "vae", 1, "smoke").write_text(truncated)
    with pytest.raises(RunFileError, match="vae_smoke_s1.json"):
        latent_runs.load_arm_runs(tmp_path, ("vae",), (0, 1), scale="smoke")
    with pytest.raises(ValueError, match="unknown arm"):
        latent_runs.load_arm_runs(tmp_path, ("pixels",))


def test_standardise_all_treats_a_trained_arm_as_the_random_one_and_random_leaves_it_raw():
    stems = {"vae": project_root() / L.MODEL_STEMS["vae"]}
    raw = L.arm_encoder("vae", 0, stems, calibration_decisions=2)
    same = L.arm_encoder("vae", 0, stems, calibration_decisions=2, standardise="all")
    assert "standardised" not in raw.name and same.name.endswith("standardised on 3 frames")
    frames = L.cr.rollout(L.CALIBRATION_SEED, max_decisions=2)["frames"]
    z = same.encode_frames(frames)
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-4)
    assert np.abs(raw.encode_frames(frames).mean(0)).max() > 1e-3  # raw codes are not centred
    with pytest.raises(ValueError, match="standardise"):
        L.LatentRLConfig(standardise="some")
    with pytest.raises(ValueError, match="standardise"):
        L.arm_encoder("vae", 0, stems, standardise="some")


def test_the_fig49_grid_reads_encoder_seed_s_mod_3_and_names_a_missing_one(tmp_path):
    from thesis_rl.repro.runners import _encoder_stem

    store = tmp_path / "ch4_encoders"
    store.mkdir()
    for s in range(3):
        (store / f"vae_paper_s{s}.pt").write_bytes(b"")
    assert _encoder_stem(store, "vae", 7, "paper") == str(store / "vae_paper_s1")
    assert _encoder_stem(store, "vae", 2, "paper") == str(store / "vae_paper_s2")
    with pytest.raises(FileNotFoundError, match="thesis-rl run ch4_encoders"):
        _encoder_stem(store, "vaegan_balanced", 0, "paper")


def test_the_grid_groups_runs_by_their_encoder_and_reads_them_three_ways():
    from thesis_rl.core.results import Run

    def run(encoder, ret):
        return Run(meta={"models": {"vae": encoder} if encoder else {}}, table={"return": ret})

    rng = np.random.default_rng(0)
    runs = {s: run(f"enc{s % 3}", rng.normal(10 * (s % 3), 1, 20)) for s in range(10)}
    groups = latent_runs.encoder_groups(runs, last=5)
    assert [len(g) for g in groups] == [4, 3, 3]  # seeds 0,3,6,9 / 1,4,7 / 2,5,8
    controls = latent_runs.encoder_groups({s: run(None, np.ones(5)) for s in range(3)}, 5)
    assert [len(g) for g in controls] == [1, 1, 1]  # a control's run is its own group
    ci = latent_runs.grid_arm_intervals(groups, n_boot=500)
    assert ci["t_encoders"].n == 3 and ci["t_runs"].n == 10
    # three encoders 10 apart: the interval over encoders is the wider one
    width = {k: e.high - e.low for k, e in ci.items()}
    assert width["t_encoders"] > width["t_runs"]
    assert latent_runs.grid_arm_intervals(groups[:1])["t_encoders"] is None
    d = latent_runs.grid_difference(groups, controls, n_boot=500)
    assert set(d) == {"t_encoders", "hierarchical", "t_runs"}
    assert d["t_encoders"].value == pytest.approx(np.mean([g.mean() for g in groups]) - 1.0)
    assert latent_runs.grid_difference(groups[:1], controls) is None
