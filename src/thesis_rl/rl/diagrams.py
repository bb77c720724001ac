"""The diagrams of the RL half of the thesis, drawn with :mod:`thesis_rl.core.diagrams`.

- :func:`agent_environment_diagram`: the reinforcement-learning loop of Fig. 2.1 (§2.1, after
  Sutton & Barto 2018, Fig. 3.1).
- :func:`dyna_ppo_diagram`: the Dyna-PPO flow of Fig. 3.3 (Algorithm 1, §3.2.4, §3.3.1), drawn
  from a :class:`thesis_rl.rl.dyna_ppo.DynaPPOConfig`, so that the horizon, the model steps, the
  MC-dropout passes, the gate and the rejection rule in the picture are the run's own.

Fig. 3.3, one epoch, clockwise from the top left: the policy collects T real steps (Alg. 1
l. 6-10); their states give the mean and standard deviation of every state dimension (l. 11);
the three models are fitted on the data (l. 13); N steps are simulated from random real
states, each next state the mean of I dropout passes (l. 15-22); the gate keeps a simulated
state only inside the confidence interval (l. 23); PPO updates the policy on the real and the
kept transitions (l. 27), and the new policy collects the next epoch.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from thesis_rl.core.diagrams import arrow, box, canvas, note
from thesis_rl.rl.dyna_ppo import DynaPPOConfig
from thesis_rl.rl.gates import GATES


def agent_environment_diagram() -> Figure:
    """The reinforcement-learning loop (thesis Fig. 2.1, after Sutton & Barto 2018, Fig. 3.1).

    The agent picks an action from the observed state; the environment answers with the next
    state and a scalar reward; the loop repeats, and the agent learns to maximise the
    discounted return (§2.1, Eq. 2.1).

    Returns
        Figure
    """
    fig, ax = canvas(2.9)
    agent = box(
        ax,
        (3.5, 2.3),
        (2.5, 0.8),
        "Agent\npolicy $\\pi(A_t \\mid S_t)$",
        role="policy",
        fontsize=10,
    )
    env = box(
        ax,
        (3.5, 0.6),
        (2.5, 0.8),
        "Environment\n$p(S_{t+1}, R_{t+1} \\mid S_t, A_t)$",
        role="env",
        fontsize=10,
    )
    arrow(
        ax,
        agent.point("right"),
        env.point("right"),
        "action $A_t$",
        via=[(5.7, agent.y), (5.7, env.y)],
        target=env,
        label_offset=(0.1, 0.0),
        ha="left",
        fontsize=9,
    )
    arrow(
        ax,
        env.point("left", 0.3),
        agent.point("left", 0.7),
        "state $S_{t+1}$",
        via=[(1.15, env.point("left", 0.3)[1]), (1.15, agent.point("left", 0.7)[1])],
        target=agent,
        label_offset=(-0.1, 0.0),
        ha="right",
        fontsize=9,
    )
    arrow(
        ax,
        env.point("left", 0.7),
        agent.point("left", 0.3),
        "reward $R_{t+1}$",
        via=[(1.75, env.point("left", 0.7)[1]), (1.75, agent.point("left", 0.3)[1])],
        target=agent,
        label_offset=(0.1, 0.0),
        ha="left",
        fontsize=9,
    )
    note(
        ax,
        (4.05, 1.45),
        "the agent maximises the return\n$G_t = \\Sigma_k\\, \\gamma^k R_{t+k}$ (Eq. 2.1)",
        fontsize=8.5,
        linespacing=1.6,
    )
    return fig


def _number(x: float) -> str:
    """``1.0`` -> ``'1'``, ``0.5`` -> ``'0.5'``, ``0.0003`` -> ``'0.0003'``."""
    return f"{x:g}"


def _gate_rule(config: DynaPPOConfig) -> str:
    """The gate's acceptance rule in words and mathtext, for the diagram (from
    :data:`thesis_rl.rl.gates.GATES` and ``config.gate_k``)."""
    k = _number(config.gate_k)
    sigma = "\\sigma" if k == "1" else f"{k}\\sigma"
    if config.gate == "centred":
        return f"keep $\\hat{{s}}_{{t+1}}$ if every\ndimension is in $\\mu \\pm {sigma}$"
    if config.gate == "literal":
        return "keep if $-\\sigma < \\hat{s}_{t+1} < \\sigma$\nin every dimension"
    if config.gate == "variance":
        return f"keep if $\\hat{{s}}_{{t+1}} \\pm$ spread\nlies in $\\mu \\pm {sigma}$"
    if config.gate == "none":
        return "no gate:\nevery simulated state is kept"
    return f"keep by the {GATES[config.gate].label} rule\n(gate {config.gate!r})"


def dyna_ppo_diagram(config: DynaPPOConfig | None = None) -> Figure:
    """Dyna-PPO with model-confidence-aware integration (thesis Fig. 3.3, Algorithm 1).

    Parameters
        config : DynaPPOConfig or None
            The run to draw; ``None`` is the default :class:`~thesis_rl.rl.dyna_ppo.DynaPPOConfig`
            (Table 3.2: T = 2048, N = 128, I = 20, dropout 0.5, the centred ±σ gate). The labels
            read ``config.ppo.horizon``, ``config.ppo.env_id``, ``config.ppo.clip_eps``,
            ``config.model_steps``, ``config.model.mc_iterations``,
            ``config.model.dropout_rate``, ``config.model.hidden_size``, ``config.gate``,
            ``config.gate_k``, ``config.rejection`` and ``config.max_rejections``.

    Returns
        Figure
    """
    cfg = DynaPPOConfig() if config is None else config
    if not isinstance(cfg, DynaPPOConfig):
        raise TypeError(f"config must be a DynaPPOConfig, got {type(cfg).__name__}")
    p, m = cfg.ppo, cfg.model
    fig, ax = canvas(4.3)
    top, bottom, h = 3.55, 1.15, 1.0
    cols = (0.78, 3.05, 5.8)
    env = box(
        ax, (cols[0], top), (1.4, h), f"Environment\n(real)\n{p.env_id}", role="env", fontsize=9
    )
    data = box(
        ax,
        (cols[1], top),
        (1.85, h),
        f"Real data $\\mathcal{{D}}$\n$T = {p.horizon}$ steps\n"
        "$\\langle s_t, a_t, r_t, s_{t+1} \\rangle$\n(Alg. 1 l. 6–10)",
        role="data",
        fontsize=9,
    )
    simulated = cfg.model_steps > 0
    fit = box(
        ax,
        (cols[2], top),
        (2.3, h),
        "Fit the models (l. 13)\n"
        f"transition VAE, dropout $p = {_number(m.dropout_rate)}$\n"
        "reward model (4 layers)\ntermination model (2 layers)"
        if simulated
        else "no models are fitted\n($N = 0$: plain PPO)",
        role="model",
        fontsize=8.5,
        dashed=not simulated,
    )
    sim = box(
        ax,
        (cols[2], bottom),
        (2.3, h),
        f"Simulate $N = {cfg.model_steps}$ steps (l. 15–22)\n"
        "from random real states\n"
        f"$\\hat{{s}}_{{t+1}}$: mean of $I = {m.mc_iterations}$ passes\n"
        "$\\hat{r}_t$: the reward model",
        role="model",
        fontsize=8.5,
        dashed=True,
    )
    gate = box(
        ax,
        (cols[1], bottom),
        (1.85, h),
        "Confidence gate (l. 23)\n" + _gate_rule(cfg),
        role="gate",
        fontsize=8.5,
    )
    update = box(
        ax,
        (cols[0], bottom),
        (1.4, h),
        "PPO update (l. 27)\non real + kept\ntransitions\n"
        f"clip $\\epsilon = {_number(p.clip_eps)}$",
        role="policy",
        fontsize=9,
    )
    arrow(ax, env, data, "collect", label_offset=(0.0, 0.16))
    arrow(ax, data, fit, "fit", label_offset=(0.0, 0.16))
    arrow(ax, fit, sim, "models", label_offset=(0.1, 0.0), ha="left")
    arrow(ax, sim, gate, "$\\hat{s}, \\hat{r}$", dashed=True, label_offset=(0.0, 0.16))
    arrow(ax, gate, update, "kept", dashed=True, label_offset=(0.0, 0.16))
    arrow(
        ax,
        data.point("bottom", 0.7),
        gate.point("top", 0.7),
        "$\\mu, \\sigma$ of each\nstate dimension (l. 11)",
        target=gate,
        label_offset=(0.1, 0.0),
        ha="left",
    )
    x_real = data.point("bottom", 0.2)[0]
    arrow(
        ax,
        data.point("bottom", 0.2),
        update.point("top", 0.75),
        "real",
        via=[(x_real, 2.35), (update.point("top", 0.75)[0], 2.35)],
        target=update,
        label_at=0.62,
    )
    arrow(
        ax,
        update.point("top", 0.25),
        env.point("bottom", 0.25),
        "new $\\pi_\\theta$",
        target=env,
        label_at=0.3,
        label_offset=(0.06, 0.0),
        ha="left",
    )
    y_low = 0.3
    if cfg.gate == "none" or not simulated:
        return fig
    if cfg.rejection == "resimulate":
        arrow(
            ax,
            gate.point("bottom", 0.5),
            sim.point("bottom", 0.5),
            via=[(gate.x, y_low), (sim.x, y_low)],
            target=sim,
            dashed=True,
        )
        rejected = (
            f"rejected: simulated again; after $R = {cfg.max_rejections}$ in a row,"
            " the epoch's model steps are skipped"
        )
        note(ax, ((gate.x + sim.x) / 2, y_low - 0.15), rejected, fontsize=7.5)
    else:
        arrow(ax, gate.point("bottom", 0.5), (gate.x, y_low), dashed=True)
        note(
            ax,
            (gate.x + 0.1, y_low),
            "rejected: dropped (Alg. 1: N candidates per epoch)",
            fontsize=7.5,
            ha="left",
        )
    return fig
