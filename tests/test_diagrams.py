"""The diagrams of Figs. 2.1, 3.3, 4.2 and 4.7: they are figures, they picture the configured
model (a changed config changes the labels), they save, and their layout holds (text inside the
figure and inside its box, no overlaps, arrows ending on their boxes)."""

import dataclasses
import inspect

import matplotlib.image as mpimg
import numpy as np
import pytest
import torch
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.patches import FancyBboxPatch

from thesis_rl.core import diagram_check, diagrams
from thesis_rl.core.diagram_check import layout_problems
from thesis_rl.core.diagrams import arrow, box, canvas
from thesis_rl.representation.carracing import CarRacingConfig
from thesis_rl.representation.generative import GenerativeConfig, model
from thesis_rl.representation.generative import diagram as gen_diagram
from thesis_rl.representation.generative.diagram import network_layers, vaegan_diagram
from thesis_rl.representation.latent import ARMS, TABLE41_PPO, LatentRLConfig
from thesis_rl.representation.latent_diagram import latent_ppo_diagram
from thesis_rl.rl import diagrams as rl_diagrams
from thesis_rl.rl.diagrams import agent_environment_diagram, dyna_ppo_diagram
from thesis_rl.rl.dyna_ppo import make_config
from thesis_rl.rl.gates import GATES
from thesis_rl.rl.simulation import REJECTION_RULES


def labels(fig: Figure) -> str:
    """Every text of the figure, one per line."""
    return "\n".join(t.get_text() for ax in fig.axes for t in ax.texts)


DIAGRAMS = {
    "agent_environment": agent_environment_diagram,
    "dyna_ppo": dyna_ppo_diagram,
    "vaegan": vaegan_diagram,
    "latent_ppo": latent_ppo_diagram,
}


# ----------------------------------------------------------------------------- all four
@pytest.mark.parametrize("name", DIAGRAMS)
def test_each_diagram_is_a_clean_column_wide_figure_that_saves(name, tmp_path):
    fig = DIAGRAMS[name]()
    assert isinstance(fig, Figure)
    assert layout_problems(fig) == []
    assert fig.get_figwidth() == pytest.approx(diagrams.WIDTH)
    path = tmp_path / f"{name}.png"
    fig.savefig(path)
    png = mpimg.imread(path)  # (H, W, 4) floats in [0, 1]
    assert png.shape[1] == 700  # the text column at 100 dpi
    assert np.all(png[..., 3] == 1.0)  # opaque: legible on a dark page
    assert np.allclose(png[0, 0, :3], 1.0)  # on white
    # shows itself in a notebook (myst_nb.glue) even before pyplot's inline backend is loaded
    assert fig._repr_png_().startswith(b"\x89PNG\r\n\x1a\n")


@pytest.mark.parametrize("name", DIAGRAMS)
def test_boxes_use_the_colour_blind_safe_palette(name):
    allowed = {to_hex(c) for c in diagrams.ROLES.values()}
    fig = DIAGRAMS[name]()
    edges = {
        to_hex(p.get_edgecolor())
        for p in fig.findobj(FancyBboxPatch)
        if (p.get_gid() or "").startswith("diagram-box-")
    }
    assert edges and edges <= allowed


def test_the_public_docstrings_are_valid_restructuredtext():
    docutils_core = pytest.importorskip("docutils.core")
    from docutils import nodes
    from docutils.parsers.rst import roles

    for role in ("mod", "func", "class", "data", "meth", "attr"):  # Sphinx's, as literals here
        roles.register_generic_role(role, nodes.literal)
    objs = [
        diagrams,
        *(getattr(diagrams, n) for n in ("canvas", "box", "layer_stack", "arrow", "note")),
        diagram_check,
        layout_problems,
        rl_diagrams,
        gen_diagram,
        network_layers,
        *DIAGRAMS.values(),
    ]
    for obj in objs:
        doc = inspect.getdoc(obj)
        assert doc, obj
        assert "|" not in doc, f"{obj.__name__}: '|' is reST substitution syntax"
        docutils_core.publish_doctree(
            doc, settings_overrides={"report_level": 2, "halt_level": 2, "warning_stream": False}
        )  # a warning raises SystemMessage


# ----------------------------------------------------------------------------- the checker
def test_layout_problems_finds_text_outside_overlaps_overflow_and_stray_arrows():
    fig, ax = canvas(2.0)
    assert layout_problems(fig) == []
    ax.text(6.9, 1.0, "this sentence runs off the right edge")
    assert any("leaves the figure" in p for p in layout_problems(fig))

    fig, ax = canvas(2.0)
    ax.text(1.0, 1.0, "one text")
    ax.text(1.1, 1.0, "another text")
    assert any("overlap" in p for p in layout_problems(fig))

    fig, ax = canvas(2.0)
    b = box(ax, (1.0, 1.0), (0.3, 0.2), "a label far too long for a box this small")
    assert b.label.get_fontsize() < 9.0  # it shrank before giving up
    assert any("sticks out of its box" in p for p in layout_problems(fig))

    fig, ax = canvas(2.0)
    a, b = box(ax, (1.0, 1.0), (1.0, 0.5), "a"), box(ax, (5.0, 1.0), (1.0, 0.5), "b")
    arrow(ax, a, b)
    assert layout_problems(fig) == []
    arrow(ax, a, (4.0, 1.8), target=b)  # ends in the air, not on b
    assert any("does not end on the border" in p for p in layout_problems(fig))
    arrow(ax, a, b.point("left"), "covering b", label_at=1.0)
    assert any("covers a box" in p for p in layout_problems(fig))


def test_box_geometry():
    fig, ax = canvas(2.0)
    b = box(ax, (2.0, 1.0), (1.0, 0.5), "b")
    assert b.point("left") == (1.5, 1.0)
    assert b.point("top", 0.25) == (1.75, 1.25)
    assert b.toward((4.0, 1.0)) == pytest.approx((2.5, 1.0))
    assert b.toward((2.0, 0.0)) == pytest.approx((2.0, 0.75))
    with pytest.raises(ValueError, match="side"):
        b.point("middle")
    with pytest.raises(ValueError, match="role"):
        box(ax, (1, 1), (1, 1), role="nonsense")
    assert diagrams.tint("#000000", 0.8) == pytest.approx((0.8, 0.8, 0.8))


# ----------------------------------------------------------------------------- Fig. 2.1
def test_agent_environment_loop_names_the_mdp_signals():
    text = labels(agent_environment_diagram())
    for s in ("Agent", "Environment", "action $A_t$", "state $S_{t+1}$", "reward $R_{t+1}$"):
        assert s in text


# ----------------------------------------------------------------------------- Fig. 3.3
def test_dyna_ppo_labels_are_the_configs():
    text = labels(dyna_ppo_diagram())  # the defaults: Table 3.2, Algorithm 1
    for s in ("$T = 2048$", "$N = 128$", "$I = 20$", "$p = 0.5$", "\\mu \\pm \\sigma", "Hopper-v5"):
        assert s in text, s
    cfg = make_config(
        env_id="Swimmer-v5",
        horizon=512,
        model_steps=64,
        mc_iterations=5,
        dropout_rate=0.25,
        gate_k=2.0,
        max_rejections=3,
    )
    text = labels(dyna_ppo_diagram(cfg))
    for s in ("$T = 512$", "$N = 64$", "$I = 5$", "$p = 0.25$", "\\mu \\pm 2\\sigma", "$R = 3$"):
        assert s in text, s
    assert "Swimmer-v5" in text and "2048" not in text
    assert "plain PPO" in labels(dyna_ppo_diagram(make_config(model_steps=0)))


@pytest.mark.parametrize("gate", GATES)
@pytest.mark.parametrize("rejection", REJECTION_RULES)
def test_dyna_ppo_every_gate_and_rejection_rule_lays_out(gate, rejection):
    fig = dyna_ppo_diagram(make_config(gate=gate, rejection=rejection))
    assert layout_problems(fig) == []


def test_dyna_ppo_refuses_a_wrong_config():
    with pytest.raises(TypeError, match="DynaPPOConfig"):
        dyna_ppo_diagram(LatentRLConfig())


# ----------------------------------------------------------------------------- Fig. 4.2
def test_network_layers_reads_shapes_norms_and_activations():
    layers = network_layers(model.Encoder(16, 3), torch.zeros(2, 3, 64, 64))
    assert [la.kind for la in layers] == ["conv"] * 4 + ["fc"] * 2
    assert [la.shape for la in layers[:4]] == [(32, 32, 32), (32, 16, 16), (64, 8, 8), (64, 4, 4)]
    assert layers[-1].shape == (32,) and layers[-1].activation is None
    assert all(la.norm and la.activation == "ReLU" for la in layers[:4])
    assert (layers[0].kernel, layers[0].stride) == (4, 2)
    dis = network_layers(model.Discriminator(3, 3), torch.zeros(2, 3, 64, 64))
    assert not dis[0].norm and dis[1].norm  # DCGAN: no batch norm on the first block
    net = torch.nn.Sequential(torch.nn.Linear(4, 3))
    net.train()
    network_layers(net, torch.zeros(2, 4))
    assert net.training  # its mode is restored


def test_vaegan_labels_follow_the_config():
    default = labels(vaegan_diagram())  # Table 4.1: CarRacing, z = 16, RGB
    for s in ("16-d code", "3×64×64", "fc 32 → μ, log σ²", "conv 64 · 8×8 +BN = f", "Eq. 4.1"):
        assert s in default, s
    cfg = GenerativeConfig(model="vaegan", latent_dim=10, channels=1, feature_layer=2)
    text = labels(vaegan_diagram(cfg))
    for s in ("10-d code", "1×64×64", "fc 20 → μ, log σ²", "conv 32 · 16×16 +BN = f"):
        assert s in text, s
    assert "16-d code" not in text
    vae = labels(vaegan_diagram(dataclasses.replace(cfg, model="vae", beta=4.0)))
    assert "Discriminator" not in vae and "Decoder" in vae and "4 × KL" in vae


def test_vaegan_reads_the_built_networks_not_constants(monkeypatch):
    monkeypatch.setattr(model, "WIDTHS", (16, 24, 48, 64))
    text = labels(vaegan_diagram())
    assert "conv 16 · 32×32 +BN" in text and "conv 24 · 16×16 +BN" in text
    assert "deconv 48 · 8×8 +BN" in text  # the decoder mirrors the widths


@pytest.mark.parametrize("feature_layer", [1, 2, 3, 4])
@pytest.mark.parametrize("model_name", ["vae", "vaegan"])
def test_vaegan_lays_out_for_every_feature_layer(feature_layer, model_name):
    cfg = GenerativeConfig(model=model_name, feature_layer=feature_layer, pixel_weight=1.0)
    assert layout_problems(vaegan_diagram(cfg)) == []


# ----------------------------------------------------------------------------- Fig. 4.7
def test_latent_ppo_labels_follow_the_config():
    text = labels(latent_ppo_diagram())  # Table 4.1
    for s in ("4 × 16 = 64-d", "fc 100, tanh", "fc 3 = $\\mu_p$", "8 frames", "96×96×3", "64×64×3"):
        assert s in text, s
    assert "$\\epsilon = 0.1$" in text and "$T = 2000$" in text
    cfg = LatentRLConfig(
        latent_dim=8,
        stack=3,
        ppo=dataclasses.replace(TABLE41_PPO, hidden_size=32, horizon=500),
        env=CarRacingConfig(action_repeat=4),
    )
    text = labels(latent_ppo_diagram(cfg))
    for s in ("3 × 8 = 24-d", "fc 32, tanh", "fc 16 → μ, log σ²", "4 frames", "$T = 500$"):
        assert s in text, s
    assert "$z_{t-2}$" in text and "$z_{t-3}$" not in text
    assert "fc 100" not in text


@pytest.mark.parametrize("arm", ARMS)
def test_latent_ppo_every_arm_lays_out(arm):
    fig = latent_ppo_diagram(LatentRLConfig(arm=arm))
    assert layout_problems(fig) == []
    if arm == "state":
        assert "5-d" in labels(fig) and "conv" not in labels(fig)


def test_latent_ppo_lays_out_the_driving_state():
    fig = latent_ppo_diagram(LatentRLConfig(arm="state", state="driving"))
    assert layout_problems(fig) == []
    assert "lateral_offset" in labels(fig) and "12-d" in labels(fig)
