"""thesis_rl: the library behind the executable reproduction of Nagata (2022).

*Towards Data Efficiency on Model-Based Reinforcement Learning: Model
Confidence and Representation* (PhD thesis, UC Irvine, 2022).

The package is laid out by concern; nothing imports upward (``core`` <- ``rl``,
``representation`` <- ``repro``). Where each thesis chapter lives:

=========================  =========================================================================
thesis                     module
=========================  =========================================================================
Ch. 2, MDPs, Dyna-Q        :mod:`thesis_rl.rl.mdp`
§2.1.7, PPO (Table 3.2)    :mod:`thesis_rl.rl.ppo`
Ch. 3, Algorithm 1         :mod:`thesis_rl.rl.dynamics` (models, gate registry),
                           :mod:`thesis_rl.rl.dyna_ppo`, :mod:`thesis_rl.rl.model_population`
§2.3, generative toys      :mod:`thesis_rl.representation.generative_toys`
Ch. 4, dSprites            :mod:`thesis_rl.representation.data.dsprites`,
                           :mod:`thesis_rl.representation.generative`,
                           :mod:`thesis_rl.representation.disentanglement`
§4.3, CarRacing            :mod:`thesis_rl.representation.carracing`,
                           :mod:`thesis_rl.representation.latent`,
                           :mod:`thesis_rl.representation.latent_probes`,
                           :mod:`thesis_rl.representation.latent_forward`
§5.1, entropy-adaptive LR  :mod:`thesis_rl.rl.bandit`, :mod:`thesis_rl.rl.nonstationary`
=========================  =========================================================================

Shared machinery is in :mod:`thesis_rl.core` (scale, seeding, results, stats, optim, configdoc,
plotting, validation, optional); the reproduction machinery (claims, scorecard, the experiment
registry, sweeps, the ``thesis-rl`` command line) is in :mod:`thesis_rl.repro`.
"""

# MKL's reproducible code path for every process of the library, before its first matrix
# product (thesis_rl.core.seeding.reproducible_blas): a run's bits then do not depend on where
# in memory its tensors lie, so a population equals its separate runs on AVX-512 CPUs too.
from thesis_rl.core import seeding as _seeding  # noqa: E402, F401

__version__ = "0.1.0"
