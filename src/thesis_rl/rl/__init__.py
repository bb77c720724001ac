"""Reinforcement-learning algorithms: finite MDPs and Dyna-Q (Ch. 2), PPO (§2.1.7), the MC-dropout
models and confidence gates with Dyna-PPO (Ch. 3), the entropy-adaptive bandit and mazes (§5.1)."""
