"""K runs' Chapter 3 models fitted in one batched loop equal K separate fits, bit for bit
(thesis_rl.rl.model_population)."""

import dataclasses

import numpy as np
import pytest
import torch

from thesis_rl.rl import dynamics as dyn
from thesis_rl.rl.model_population import FitRequest, ModelPopulation

OBS, ACT = 5, 2
torch.set_num_threads(1)  # as every run sets it (thesis_rl.rl.ppo.Runner)


def data(seed: int, n: int):
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, OBS))
    act = rng.uniform(-1, 1, (n, ACT))
    nxt = obs + 0.1 * rng.normal(size=(n, OBS))
    nxt[3] = np.nan  # a row whose next state is unknown
    return obs, act, rng.normal(size=n), nxt, rng.random(n) < 0.05


def same_model(a: dyn.EnvModel, b: dyn.EnvModel) -> bool:
    return (
        torch.equal(a.opt.flat, b.opt.flat)
        and torch.equal(a.opt.m, b.opt.m)
        and torch.equal(a.opt.v, b.opt.v)
        and a.opt.t == b.opt.t
        and torch.equal(a.gen.get_state(), b.gen.get_state())
    )


SMALL = dyn.ModelConfig(hidden_size=16, fit_passes=2)  # Table 3.2's, narrower
CONFIGS = {
    "table 3.2": SMALL,
    "window, early stopping": dataclasses.replace(
        SMALL, fit_passes=4, replay_size=500, early_stopping=True, minibatch_size=64
    ),
    "no dropout, delta, state-action rewards": dataclasses.replace(
        SMALL, dropout_rate=0.0, target="delta", reward_inputs="state_action"
    ),
}


@pytest.mark.parametrize("cfg", CONFIGS.values(), ids=CONFIGS.keys())
def test_a_batched_fit_equals_separate_fits(cfg):
    """Unequal data (300, 300 and 90 rows: 3, 3 and 1 minibatches a pass) are masked: the
    small run steps only while it has minibatches, and each run stops early on its own."""
    sizes = (300, 300, 90)
    alone = [dyn.EnvModel(OBS, ACT, cfg, s) for s in range(3)]
    together = [dyn.EnvModel(OBS, ACT, cfg, s) for s in range(3)]
    pop = ModelPopulation(together)
    for epoch in range(3):
        ds = [data(10 * epoch + s, n) for s, n in enumerate(sizes)]
        assert [m.fit(*d) for m, d in zip(alone, ds)] == pop.fit(ds)
        assert all(same_model(a, b) for a, b in zip(alone, together))
    assert together[2].opt.t < together[0].opt.t  # the small run took fewer steps
    o, a = torch.zeros(4, OBS), torch.zeros(4, ACT)
    for x, y in zip(alone, together):  # and each still predicts on its own
        assert all(torch.equal(p, q) for p, q in zip(x.predict(o, a), y.predict(o, a)))


def test_a_model_fits_the_same_in_populations_of_any_size():
    cfg = CONFIGS["table 3.2"]
    ds = [data(s, 200) for s in range(4)]
    small = [dyn.EnvModel(OBS, ACT, cfg, s) for s in range(2)]
    big = [dyn.EnvModel(OBS, ACT, cfg, s) for s in range(4)]
    assert ModelPopulation(small).fit(ds[:2]) == ModelPopulation(big).fit(ds)[:2]
    assert same_model(small[1], big[1])


def test_requests_are_served_together_and_models_move_between_populations():
    """serve_together fits the models of one config together, any other alone; a model
    taken into another population (a run finished, a subset left) still fits exactly."""
    cfg = CONFIGS["table 3.2"]
    other = dataclasses.replace(cfg, hidden_size=32)
    alone = [dyn.EnvModel(OBS, ACT, c, s) for s, c in enumerate((cfg, cfg, cfg, other))]
    shared = [dyn.EnvModel(OBS, ACT, c, s) for s, c in enumerate((cfg, cfg, cfg, other))]
    for epoch, rows in enumerate(([0, 1, 2, 3], [0, 1], [0, 1, 2, 3])):
        ds = {i: data(10 * epoch + i, 150) for i in rows}
        requests = [FitRequest(shared[i], ds[i]) for i in rows]
        assert FitRequest.serve_together(requests) == [alone[i].fit(*ds[i]) for i in rows]
        assert all(q.seconds > 0 for q in requests)
    assert all(same_model(a, b) for a, b in zip(alone, shared))


def test_a_served_population_lives_as_long_as_its_models():
    """serve_together keeps each group's population for the next fit, and no longer than the
    models: a finished run's models are freed."""
    import gc
    import weakref

    cfg = CONFIGS["table 3.2"]
    models = [dyn.EnvModel(OBS, ACT, cfg, s) for s in range(2)]
    for epoch in range(2):
        FitRequest.serve_together(
            [FitRequest(m, data(epoch + i, 120)) for i, m in enumerate(models)]
        )
        if epoch == 0:
            first = models[0]._fit_population
    assert models[1]._fit_population is first  # built once, reused
    refs = [weakref.ref(m) for m in models]
    del models, first
    gc.collect()
    assert all(r() is None for r in refs)


def test_models_that_cannot_share_a_fit_are_refused():
    cfg = CONFIGS["table 3.2"]
    with pytest.raises(ValueError, match="one config"):
        ModelPopulation(
            [dyn.EnvModel(OBS, ACT, cfg, 0), dyn.EnvModel(OBS, ACT, cfg, 1, ensemble=1)]
            + [dyn.EnvModel(OBS, ACT, dataclasses.replace(cfg, hidden_size=8), 2)]
        )
    with pytest.raises(ValueError, match="one transition model"):
        ModelPopulation([dyn.EnvModel(OBS, ACT, cfg, s, ensemble=2) for s in range(2)])
