"""Chapter 3: the MC-dropout transition model, the gates, gated simulation and Dyna-PPO."""

import dataclasses

import numpy as np
import pytest
import torch

from thesis_rl.repro import dyna_grid
from thesis_rl.rl import dyna_ppo, gates, ppo, simulation
from thesis_rl.rl.dynamics import EnvModel, ModelConfig, TransitionVAE


# ----------------------------------------------------------------------------- MC-dropout
def test_batched_mc_passes_equal_separate_passes_with_the_same_masks():
    torch.manual_seed(0)
    vae = TransitionVAE(obs_dim=4, act_dim=2, hidden=16, dropout_rate=0.5)
    x = torch.randn(5, 6)
    iters, b = 7, 5
    gen = torch.Generator().manual_seed(3)
    mean, std = vae.mc_predict(x, iters, "mean", gen)
    # the same masks, drawn again from the same generator state, applied one pass at a time
    gen = torch.Generator().manual_seed(3)
    m1, m2 = vae.masks(iters * b, gen)
    z = vae.encode(x)[0]
    passes = torch.stack(
        [vae.decode(z, (m1[i * b : (i + 1) * b], m2[i * b : (i + 1) * b])) for i in range(iters)]
    )
    torch.testing.assert_close(mean, passes.mean(0))
    torch.testing.assert_close(std, passes.std(0, unbiased=False))


def test_mc_spread_is_positive_with_dropout_and_zero_without():
    torch.manual_seed(0)
    x = torch.randn(8, 6)
    with_dropout = TransitionVAE(4, 2, 32, dropout_rate=0.5)
    _, std = with_dropout.mc_predict(x, 20)
    assert (std > 0).all()
    without = TransitionVAE(4, 2, 32, dropout_rate=0.0)
    _, std = without.mc_predict(x, 20)
    assert torch.equal(std, torch.zeros_like(std))


def test_transition_model_error_falls_on_a_linear_system():
    rng = np.random.default_rng(0)
    d_s, d_a, n = 3, 2, 2048
    a_mat = np.array([[0.9, 0.1, 0.0], [0.0, 0.8, 0.2], [0.1, 0.0, 0.95]])
    b_mat = rng.normal(size=(d_a, d_s)) * 0.5
    model = EnvModel(d_s, d_a, ModelConfig(target="next_state"), seed=0)

    def data():
        s = rng.normal(size=(n, d_s))
        a = rng.uniform(-1, 1, size=(n, d_a))
        return s, a, s @ a_mat.T + a @ b_mat

    s_test, a_test, y_test = data()

    def error():
        pred = model.predict(
            torch.as_tensor(s_test, dtype=torch.float32),
            torch.as_tensor(a_test, dtype=torch.float32),
        )[0]
        return float(np.sqrt(((pred.numpy() - y_test) ** 2).mean()))

    s, a, y = data()
    model.fit(s, a, np.zeros(n), y, np.zeros(n, bool))
    first = error()
    for _ in range(8):
        s, a, y = data()
        model.fit(s, a, np.zeros(n), y, np.zeros(n, bool))
    assert error() < 0.8 * first < 0.8 * float(y_test.std())


# ----------------------------------------------------------------------------- the gates
def test_centred_gate_needs_every_dimension_inside_k_sigma():
    mu, sigma = np.array([10.0, -5.0]), np.array([1.0, 2.0])
    states = np.array([[10.5, -5.0], [11.5, -5.0], [10.0, -2.0], [10.0, -7.9]])
    assert gates.centred_gate(states, mu, sigma, 1.0).tolist() == [True, False, False, False]
    assert gates.centred_gate(states, mu, sigma, 2.0).tolist() == [True, True, True, True]


def test_literal_gate_is_not_centred_on_the_mean():
    sigma = np.array([1.0, 2.0])
    # the state at the empirical mean (10, -5) is rejected by the printed -σ < ŝ < σ
    assert gates.literal_gate(
        np.array([[10.0, -5.0], [0.5, -1.9], [0.5, 2.1]]), sigma
    ).tolist() == [False, True, False]


def test_uncertainty_gate_compares_the_scaled_spread_with_its_threshold():
    sigma = np.array([1.0, 10.0])
    spread = np.array([[0.1, 1.0], [0.5, 5.0]])
    score = gates.uncertainty_score(spread, sigma)
    np.testing.assert_allclose(score, [0.1, 0.5])
    assert gates.uncertainty_gate(score, 0.3).tolist() == [True, False]


def test_real_state_reference_and_independent_gaussian_rate():
    obs = np.random.default_rng(0).normal(size=(200_000, 3))
    ref = gates.real_state_acceptance(obs)
    assert ref["centred"] == pytest.approx(gates.gaussian_all_dims(1.0, 3), abs=0.005)
    assert gates.gaussian_all_dims(1.0, 11) == pytest.approx(0.6827**11, rel=1e-3)


# ----------------------------------------------------------------------------- simulation
class CountingModel:
    """A stand-in model: s' = s + 1, r = 1, terminal once s'[0] reaches ``horizon``."""

    def __init__(self, horizon=3):
        self.gen = torch.Generator().manual_seed(0)
        self.horizon = horizon

    def predict(self, obs, act):
        nxt = obs + 1.0
        return (
            nxt,
            torch.zeros_like(obs),
            torch.ones(obs.shape[0]),
            (nxt[:, 0] >= self.horizon).float(),
        )


def _agent():
    torch.manual_seed(0)
    return ppo.ActorCritic(2, 1, 8)


def _cfg(**kw):
    return dataclasses.replace(dyna_ppo.DynaPPOConfig(), **kw)


def test_simulated_segments_end_at_predicted_terminations_with_correct_gae_boundaries():
    agent, starts = _agent(), np.zeros((4, 2))
    res = simulation.simulate(
        agent,
        CountingModel(3),
        starts,
        _cfg(model_steps=7),
        lambda x, s: np.ones(len(x), bool),
        -np.ones(1),
        np.ones(1),
        np.random.default_rng(0),
    )
    b = res.batch
    assert not res.skipped and len(b) == 7 and bool(b.simulated.all())
    assert b.terminated.tolist() == [False, False, True, False, False, True, False]
    assert b.ends.tolist() == [False, False, True, False, False, True, True]
    assert b.obs[:, 0].tolist() == [
        0,
        1,
        2,
        0,
        1,
        2,
        0,
    ]  # restart from a real state after each termination
    gamma, lam = 0.99, 0.95
    adv, _ = b.advantages(gamma, lam)
    v, nv = b.values.numpy(), b.next_values.numpy()
    assert adv[2].item() == pytest.approx(1.0 - v[2], abs=1e-5)  # terminal: no bootstrap
    assert adv[6].item() == pytest.approx(
        1.0 + gamma * nv[6] - v[6], abs=1e-5
    )  # cut: bootstrap from V(ŝ')
    d1 = 1.0 + gamma * nv[1] - v[1]
    assert adv[1].item() == pytest.approx(d1 + gamma * lam * adv[2].item(), abs=1e-5)


def test_rejected_transitions_are_simulated_again():
    calls = {"n": 0}

    def gate(x, s):  # reject the first three candidates, then accept everything
        calls["n"] += 1
        return np.full(len(x), calls["n"] > 3)

    res = simulation.simulate(
        _agent(),
        CountingModel(100),
        np.zeros((4, 2)),
        _cfg(model_steps=5, max_rejections=10),
        gate,
        -np.ones(1),
        np.ones(1),
        np.random.default_rng(0),
    )
    assert not res.skipped and len(res.batch) == 5
    assert (res.candidates, res.accepted) == (8, 5)


def test_model_steps_are_skipped_after_r_rejections_in_a_row():
    res = simulation.simulate(
        _agent(),
        CountingModel(100),
        np.zeros((4, 2)),
        _cfg(model_steps=5, max_rejections=4),
        lambda x, s: np.zeros(len(x), bool),
        -np.ones(1),
        np.ones(1),
        np.random.default_rng(0),
    )
    assert res.skipped and res.batch is None and res.candidates == 4


def test_parallel_rollouts_keep_exactly_n_steps():
    res = simulation.simulate(
        _agent(),
        CountingModel(4),
        np.zeros((4, 2)),
        _cfg(model_steps=10, parallel_rollouts=3),
        lambda x, s: np.ones(len(x), bool),
        -np.ones(1),
        np.ones(1),
        np.random.default_rng(0),
    )
    assert len(res.batch) == 10 and bool(res.batch.ends[-1])


# ----------------------------------------------------------------------------- Table 3.1
def test_improvement_ratio_literal_and_sign_safe():
    base, better = np.array([-200.0, -100.0]), np.array([-100.0, -50.0])
    assert dyna_grid.improvement_ratio(better, base) == pytest.approx(-50.0)  # literal: sign flips
    assert dyna_grid.improvement_ratio(better, base, sign_safe=True) == pytest.approx(50.0)
    assert dyna_grid.improvement_ratio(
        np.array([110.0, np.nan]), np.array([100.0, 5.0])
    ) == pytest.approx(10.0)


def _run(**cols):
    from thesis_rl.core.results import Run

    return Run(meta={}, table={k: np.asarray(v, float) for k, v in cols.items()})


def test_gate_summary_pools_candidates_and_counts_skipped_and_partial_epochs():
    nan = np.nan
    gated = _run(  # epoch 1 all accepted, epoch 2 skipped after 10 of 40, epoch 3 half kept
        sim_candidates=[10, 40, 20],
        sim_accepted=[10, 10, 10],
        sim_kept=[10, 0, 10],
        sim_skipped=[0, 1, 0],
        selection_kl=[nan, 0.3, 0.1],
    )
    s = dyna_grid.gate_summary({("g", "E", 0): gated, ("other", "E", 0): gated}, "g", "E")
    assert s["seeds"] == 1
    assert s["accepted"] == pytest.approx(30 / 70)  # not the mean of 1, 1/4, 1/2
    assert s["kept"] == pytest.approx(20 / 70)  # the skipped epoch's 10 are thrown away
    assert s["skipped"] == pytest.approx(1 / 3)
    assert s["partial"] == pytest.approx(2 / 3)
    assert s["selection KL"] == pytest.approx(0.2)
    with pytest.raises(KeyError, match="no runs"):
        dyna_grid.gate_summary({}, "g", "E")


def test_validity_averages_seeds_and_scores_the_model_against_copying_the_state():
    n = 8
    cols = {}
    for k in (1, 5, 10):
        cols[f"err{k}_model"] = np.full(n, 0.1 * k)
        cols[f"err{k}_copy"] = np.full(n, 0.4 * k)
        cols[f"err{k}_mean"] = np.ones(n)
        cols[f"err{k}_linear"] = np.full(n, 0.2 * k)
    good = _run(update=np.arange(n), **cols)
    bad = _run(update=np.arange(n), **{**cols, "err1_model": np.full(n, 0.6)})
    table, beats = dyna_grid.validity({("m", "E", 0): good, ("m", "E", 1): bad}, "m", "E")
    assert table.loc["1-step", "model"] == pytest.approx(0.35)
    assert table.loc["5-step", "copy"] == pytest.approx(2.0)
    np.testing.assert_allclose(beats, [0.75, -0.5])  # 1 - 0.1/0.4, 1 - 0.6/0.4


def test_same_as_base_counts_seeds_equal_to_ppo_and_the_simulations_kept():
    ppo = _run(real_reward_sum=[1.0, 2.0, 3.0])
    skips = _run(real_reward_sum=[1.0, 2.0, 3.0], sim_kept=[0, 0, 0], sim_skipped=[1, 1, 1])
    keeps = _run(real_reward_sum=[1.0, 2.5, 3.0], sim_kept=[0, 128, 0], sim_skipped=[1, 0, 1])
    runs = {("ppo", "E", 0): ppo, ("ppo", "E", 1): ppo, ("g", "E", 0): skips}
    runs |= {("g", "E", 1): keeps, ("g", "E", 2): skips}  # seed 2 has no PPO run
    s = dyna_grid.same_as_base(runs, "E", "g")
    assert s == {
        "seeds": 3,
        "kept": 128,
        "skipped": pytest.approx(8 / 9),
        "identical": 1,
        "paired": 2,
    }
    with pytest.raises(KeyError, match="no runs"):
        dyna_grid.same_as_base(runs, "E", "missing")


def test_error_ratios_are_per_seed_means_after_the_first_epochs():
    n = 10
    a = _run(
        update=np.arange(n),
        err1_model=np.r_[np.full(5, 9.0), np.full(5, 1.0)],
        err1_linear=np.full(n, 2.0),
        err5_model=np.full(n, 1.0),
        err5_linear=np.full(n, 4.0),
    )
    b = _run(
        update=np.arange(n),
        err1_model=np.full(n, 3.0),
        err1_linear=np.full(n, 2.0),
        err5_model=np.full(n, 1.0),
        err5_linear=np.full(n, 4.0),
    )
    runs = {("m", "E", 0): a, ("m", "E", 1): b}
    np.testing.assert_allclose(dyna_grid.error_ratios(runs, "m", "E"), [0.5, 1.5])
    np.testing.assert_allclose(dyna_grid.error_ratios(runs, "m", "E", k=5), [0.25, 0.25])


def test_early_late_gaps_shrink_when_the_late_epochs_agree():
    base = _run(real_reward_sum=[100.0] * 6)
    arm = _run(real_reward_sum=[120, 120, 110, 110, 100, 100])
    runs = {("ppo", "E", 0): base, ("a", "E", 0): arm}
    np.testing.assert_allclose(dyna_grid.early_late_gaps(runs, "E", "a"), [20.0])
    np.testing.assert_allclose(dyna_grid.early_late_gaps(runs, "E", "a", epochs=3), [20.0 - 10.0])


# ----------------------------------------------------------------------------- the agent
SMALL = dict(
    env_id="Pendulum-v1",
    total_steps=512,
    horizon=256,
    model_steps=16,
    model_fit_passes=1,
    model_mc_iterations=4,
    diagnostics_every=1,
)


def test_same_seed_same_dyna_ppo_curve_and_other_seed_differs():
    cfg = dyna_ppo.make_config(**SMALL)
    a, b = dyna_ppo.train(cfg, 0, scale="smoke"), dyna_ppo.train(cfg, 0, scale="smoke")
    for k in (
        "mean_return",
        "real_reward_sum",
        "model_loss",
        "sim_kept",
        "pilot_accept_k1",
        "onestep_error",
    ):
        np.testing.assert_array_equal(a.curve[k], b.curve[k])
    c = dyna_ppo.train(cfg, 1, scale="smoke")
    assert not np.array_equal(a.curve["real_reward_sum"], c.curve["real_reward_sum"])
    assert a.curve["simulated_steps"].tolist() == a.curve["sim_kept"].tolist()


@pytest.mark.parametrize("gate", ["uncertainty", "ensemble", "random", "literal"])
def test_every_gate_runs(gate, tmp_path):
    cfg = dyna_ppo.make_config(**{**SMALL, "gate": gate, "model_ensemble_size": 2})
    out = tmp_path / "run.json.gz"
    res = dyna_ppo.train(cfg, 0, scale="smoke", run_path=out)
    assert out.exists() and len(res.curve["sim_kept"]) == 2
    assert res.curve["sim_skipped"][0] == (
        gate in ("uncertainty", "ensemble")
    )  # no held-out reference yet


def test_ppo_arm_fits_no_model():
    res = dyna_ppo.train(dyna_ppo.make_config(**{**SMALL, "model_steps": 0}), 0, scale="smoke")
    assert res.curve["sim_kept"].tolist() == [0, 0] and np.isnan(res.curve["model_loss"]).all()


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(model_steps=-1), "model_steps"),
        (dict(gate_k=0.0), "gate_k"),
        (dict(gate="sigma"), "gate"),
        (dict(model_dropout_rate=1.0), "dropout_rate"),
        (dict(model_dropout_rate=-0.1), "dropout_rate"),
        (dict(model_mc_iterations=0), "mc_iterations"),
        (dict(max_rejections=0), "max_rejections"),
        (dict(model_target="velocity"), "target"),
        (dict(nonsense=1), "nonsense"),
    ],
)
def test_bad_config_is_a_clear_error(kw, field):
    with pytest.raises(ValueError, match=field):
        dyna_ppo.make_config(**kw)


def test_gate_width_must_be_positive():
    with pytest.raises(ValueError, match="k must be > 0"):
        gates.centred_gate(np.zeros((1, 2)), np.zeros(2), np.ones(2), 0.0)


def test_image_observations_are_refused():
    with pytest.raises(ValueError, match="flat Box"):
        dyna_ppo.train(
            dyna_ppo.make_config(env_id="CarRacing-v3", total_steps=2048), 0, scale="smoke"
        )


def test_grid_tasks_are_unique_and_named_by_arm_env_seed(tmp_path):
    tasks = dyna_grid.grid_tasks(tmp_path)
    names = [t.name for t in tasks]
    assert len(names) == len(set(names)) == 45 + 12 * 3
    assert names[0] == "ppo__Pendulum-v1_paper_s0"
    assert all(
        t.params["total_steps"] == 100_000 for t in tasks if t.params["env_id"] == "Pendulum-v1"
    )


def test_load_deciding_keys_runs_by_arm_env_seed_and_the_1m_runs_apart(tmp_path):
    from thesis_rl.core import results
    from thesis_rl.repro import dyna_grid

    for name in ("ppo__Hopper-v5_paper_s3", "dyna_res__Hopper-v5__1M_paper_s1"):
        results.save_run(tmp_path / f"{name}.json", {"x": [1.0]}, config={}, seed=0, scale="paper")
    (tmp_path / "dyna_ci_res__Hopper-v5_paper_s0.json.ckpt").write_bytes(b"unfinished")
    runs = dyna_grid.load_deciding(tmp_path)
    assert sorted(runs) == [("dyna_res", "Hopper-v5/1M", 1), ("ppo", "Hopper-v5", 3)]
