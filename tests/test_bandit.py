"""Checks of thesis_rl.rl.bandit (thesis §5.1, Eq. 5.1): closed forms, the flip, convergence,
seeding, errors."""

import math

import numpy as np
import pytest

from thesis_rl.rl import bandit
from thesis_rl.rl.bandit import BanditConfig, Scheme


def small(**kw) -> BanditConfig:
    base = dict(runs=20, n_iterations=600, flip_at=300, window=50)
    base.update(kw)
    return BanditConfig(**base)


def test_entropy_uniform_is_ln2_and_deterministic_is_zero():
    assert bandit.entropy(np.array([0.5, 0.5])) == pytest.approx(math.log(2))
    assert bandit.entropy(np.array([1.0, 0.0])) == 0.0
    assert bandit.entropy(np.array([[0.0, 1.0], [0.25, 0.75]])) == pytest.approx(
        [0.0, -(0.25 * math.log(0.25) + 0.75 * math.log(0.75))]
    )


def test_softmax_is_a_distribution_and_favours_the_larger_value():
    pi = bandit.softmax(np.array([[0.8, 0.2], [0.0, 0.0]]), temperature=0.2)
    np.testing.assert_allclose(pi.sum(axis=-1), 1.0)
    assert pi[0, 0] == pytest.approx(1 / (1 + math.exp(-3.0)))
    np.testing.assert_allclose(pi[1], [0.5, 0.5])


def test_eq_5_1_at_known_inputs():
    assert bandit.entropy_adaptive_lr(0.5, 0.01, 0.2, 0.1) == pytest.approx(0.01 + 0.3 * 0.1)
    assert bandit.entropy_adaptive_lr(0.0, 0.01, 0.2, 0.1) == pytest.approx(
        0.0
    )  # 0.01 - 0.02 clipped at 0
    assert bandit.entropy_adaptive_lr(5.0, 0.5, 0.0, 1.0) == 1.0  # clipped at learning_rate_max
    cfg = BanditConfig()
    # the default constants make the dynamic rate span the static range [0.001, 0.005] (Fig. 5.3)
    assert bandit.entropy_adaptive_lr(
        math.log(2), cfg.base_lr, cfg.const, cfg.uncertainty_weight
    ) == pytest.approx(0.005)
    assert bandit.entropy_adaptive_lr(
        0.0, cfg.base_lr, cfg.const, cfg.uncertainty_weight
    ) == pytest.approx(0.001)


def test_flip_happens_exactly_at_the_configured_iteration():
    cfg = small(flip_at=123)
    np.testing.assert_array_equal(bandit.reward_probabilities(cfg, 122), [0.8, 0.2])
    np.testing.assert_array_equal(bandit.reward_probabilities(cfg, 123), [0.2, 0.8])
    # in the simulation: both arms pay surely before the flip and never after, so the
    # reward at each iteration says exactly which regime the bandit was in
    cfg = small(flip_at=123, n_iterations=300, reward_probs=(1.0, 1.0), flipped_probs=(0.0, 0.0))
    res = bandit.train(cfg, [bandit.static(0.1), bandit.dynamic(cfg)])
    expected = (np.arange(300) < 123).astype(float)
    np.testing.assert_array_equal(res.reward_mean, np.stack([expected, expected]))


def test_static_agent_q_a_converges_to_0_8_before_the_flip():
    cfg = BanditConfig(runs=50, seed=3)
    res = bandit.train(cfg, [bandit.static(0.005)])
    q_before = res.q_a[0, :, cfg.flip_at - 1]
    assert q_before.mean() == pytest.approx(0.8, abs=0.03)
    q_end = res.q_a[0, :, -1]
    assert q_end.mean() < 0.4  # and heads for 0.2 after the flip


def test_seeded_runs_are_identical_twice():
    cfg = small(seed=11)
    a, b = bandit.train(cfg), bandit.train(cfg)
    np.testing.assert_array_equal(a.q_a, b.q_a)
    np.testing.assert_array_equal(a.p_a, b.p_a)
    c = bandit.train(small(seed=12))
    assert not np.array_equal(a.q_a, c.q_a)


def test_dynamic_rate_is_high_when_uncertain_and_falls_as_the_policy_sharpens():
    cfg = small()
    res = bandit.train(cfg, [bandit.dynamic(cfg)])
    assert res.lr_mean[0, 0] == pytest.approx(0.005)  # uniform policy at the start: H = ln 2
    assert res.lr_mean[0, cfg.flip_at - 1] < 0.004


def test_metrics_on_hand_made_curves():
    T, flip, window = 10, 5, 2
    curve = np.array([[0.0, 0.2, 0.4, 0.8, 0.8, 0.7, 0.5, 0.4, 0.2, 0.2]])
    assert bandit.pre_flip_gap(curve, 0.8, flip, window)[0] == pytest.approx(0.0)
    # halfway from 0.8 to 0.2 is 0.5, first reached at index 6 = 2nd iteration after the flip
    assert bandit.halfway_time(curve, 0.2, flip, window)[0] == 2
    assert bandit.post_flip_area(curve, 0.2, flip)[0] == pytest.approx(0.5 + 0.3 + 0.2)
    never = np.full((1, T), 0.8)
    assert bandit.halfway_time(never, 0.2, flip, window)[0] == T - flip  # censored


def test_metrics_of_a_result_have_one_value_per_scheme_and_run():
    cfg = small()
    res = bandit.train(cfg)
    for qty in ("q_a", "p_a"):
        m = bandit.metrics(res, qty)
        assert set(m) == {"pre_flip_gap", "halfway_time", "post_flip_area"}
        assert all(v.shape == (len(res.schemes), cfg.runs) for v in m.values())
    with pytest.raises(ValueError, match="quantity"):
        bandit.metrics(res, "q_b")
    with pytest.raises(ValueError, match="no scheme named"):
        res.index("nope")


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(reward_probs=(1.2, 0.2)), "reward_probs"),
        (dict(flipped_probs=(0.2, -0.1)), "flipped_probs"),
        (dict(static_learning_rates=(0.001, -0.01)), "static learning rate"),
        (dict(base_lr=-0.003), "base_lr"),
        (dict(uncertainty_weight=-1.0), "uncertainty_weight"),
        (dict(flip_at=3000), "horizon"),
        (dict(flip_at=5000), "horizon"),
        (dict(temperature=0.0), "temperature"),
        (dict(runs=0), "runs"),
    ],
)
def test_invalid_config_raises_value_error(kw, match):
    with pytest.raises(ValueError, match=match):
        BanditConfig(**kw)


def test_invalid_scheme_raises_value_error():
    with pytest.raises(ValueError, match="base_lr"):
        Scheme("bad", -0.1)
    with pytest.raises(ValueError, match="learning rate"):
        bandit.static(-0.001)
    with pytest.raises(ValueError, match="at least one scheme"):
        bandit.train(small(), [])


def test_estimates_versus_and_best_static():
    cfg = small(runs=30)
    res = bandit.train(cfg)
    est = bandit.estimates(res)
    assert set(est) == {s.name for s in res.schemes}
    e = est["dynamic"]["post_flip_area"]
    assert e.low <= e.value <= e.high and e.n == 30
    best = bandit.best_static(res)
    m = bandit.metrics(res)
    for k in bandit.METRICS:
        means = {s.name: m[k][i].mean() for i, s in enumerate(res.schemes) if s.is_static}
        assert best[k] == min(means, key=means.get)
    d = bandit.versus(res, "static 0.001", "static 0.005")
    # a 5x larger rate gets much closer to 0.8 within 300 iterations: a clear positive difference
    assert d["pre_flip_gap"].low > 0
    with pytest.raises(ValueError, match="no static scheme"):
        bandit.best_static(bandit.train(cfg, [bandit.dynamic(cfg)]))


def test_sensitivity_grid_shapes_and_rate_ranges():
    cfg = small(runs=10, static_learning_rates=(0.002, 0.005))
    out = bandit.sensitivity(
        cfg, weights=[0.0, cfg.uncertainty_weight], consts=[0.0, bandit.LN2 / 2, bandit.LN2]
    )
    assert all(v.shape == (3, 2) for v in out.values())
    assert ((0 <= out["wins"]) & (out["wins"] <= 3)).all()
    np.testing.assert_allclose(out["lr_at_uniform"][:, 0], cfg.base_lr)  # weight 0 = static base_lr
    np.testing.assert_allclose(out["lr_at_uniform"][1, 1], 0.005)
    np.testing.assert_allclose(out["lr_at_peaky"][1, 1], 0.001)


def test_train_matches_a_plain_python_reference_loop():
    """The vectorised simulation against a scalar re-implementation fed the same random numbers."""
    cfg = small(runs=1, n_iterations=400, flip_at=200, seed=5)
    res = bandit.train(cfg, [bandit.dynamic(cfg)])
    rng = np.random.default_rng(cfg.seed)
    q = [cfg.initial_q, cfg.initial_q]
    ref = []
    for t in range(cfg.n_iterations):
        p = cfg.reward_probs if t < cfg.flip_at else cfg.flipped_probs
        ea, eb = math.exp(q[0] / cfg.temperature), math.exp(q[1] / cfg.temperature)
        pi_a = ea / (ea + eb)
        h = -sum(x * math.log(x) for x in (pi_a, 1 - pi_a) if x > 0)
        lr = min(1.0, max(0.0, cfg.base_lr + (h - cfg.const) * cfg.uncertainty_weight))
        u_action, u_reward = rng.random(1)[0], rng.random(1)[0]
        a = 0 if u_action < pi_a else 1
        r = 1.0 if u_reward < p[a] else 0.0
        q[a] += lr * (r - q[a])
        ref.append(q[0])
    np.testing.assert_allclose(res.q_a[0, 0], np.array(ref, dtype=np.float32), rtol=1e-6)
