"""thesis_rl: the library behind the executable reproduction of Nagata (2022).

*Towards Data Efficiency on Model-Based Reinforcement Learning: Model
Confidence and Representation* (PhD thesis, UC Irvine, 2022).

Modules, one per thesis idea (see the book for the narrative):

- :mod:`thesis_rl.scale`    -- the ``THESIS_RL_SCALE`` switch (smoke / book / paper)
- :mod:`thesis_rl.seeding`  -- one call seeds Python, NumPy, torch and an environment
- :mod:`thesis_rl.results`  -- atomic, validated result files and checkpoints
- :mod:`thesis_rl.stats`    -- bootstrap confidence intervals, IQM
- :mod:`thesis_rl.claims`   -- the claims registry behind the reproduction scorecard
- :mod:`thesis_rl.plotting` -- mean-and-band learning-curve plots
- :mod:`thesis_rl.mdp`      -- finite MDPs, dynamic programming, Q-learning, Dyna-Q (Ch. 2)
- :mod:`thesis_rl.ppo`      -- PPO for continuous control, with a seam for simulated transitions (§2.1.7, Table 3.2)
- :mod:`thesis_rl.dynamics`, :mod:`thesis_rl.dyna_ppo` -- the MC-dropout transition model, the reward and termination
  models, the confidence gates and Dyna-PPO (Ch. 3, Algorithm 1)
- :mod:`thesis_rl.sweep`    -- resumable grids of experiments x seeds, one process per core
- :mod:`thesis_rl.configdoc` -- hyperparameter tables generated from the config dataclasses
- :mod:`thesis_rl.data.dsprites`, :mod:`thesis_rl.generative`, :mod:`thesis_rl.disentanglement`
  -- generated dSprites, VAE / beta-VAE / VAE-GAN, disentanglement metrics (Ch. 4)
- :mod:`thesis_rl.carracing` -- CarRacing-v3 with action repeat 8 that draws only the frames the agent sees,
  64 x 64 frames, ground-truth car state and resumable random-policy rollouts (§4.3, Table 4.1)
- :mod:`thesis_rl.bandit`, :mod:`thesis_rl.nonstationary` -- the entropy-adaptive learning rate (Eq. 5.1) on
  the flipping bandit and the blocking / shortcut mazes (§5.1)
"""

__version__ = "0.1.0"
