"""Disentanglement metrics on dSprites: Higgins et al. (2017a) classifier metric, FactorVAE score,
MIG, DCI.

The thesis (Section 4.3.2, "Disentanglement Measure", Figures 4.10 and 4.11)
scores VAE and VAE/GAN with the classifier metric of Higgins et al. (2017a):
fix one generative factor, randomise the others, encode L pairs of images,
average ``|z1 - z2|`` over the pairs as one classifier input, and predict which
factor was fixed with "a simple multi-layer perceptron with two linear layers,
followed by a ReLU activation layer for each and a softmax layer for the
output", trained for 300 epochs; the cross-entropy over the epochs is Fig. 4.11,
averaged over 10 seeds. Because the thesis explains its surprising result by
"mismatches between several different metrics" (Zaidi et al. 2020), we add

- the FactorVAE score (Kim & Mnih 2018): majority-vote classifier on the
  index of the least-variant (std-normalised) latent when one factor is fixed;
- the Mutual Information Gap, MIG (Chen et al. 2018), with histogram
  discretisation of the codes (20 bins, as disentanglement_lib);
- DCI disentanglement (Eastwood & Williams 2018), from the feature
  importances of one random forest per factor.

The factors scored are dSprites' five varying factors: shape, scale,
orientation, x, y (colour is constant). Chance level is 1/5 for the two
classifier metrics and 0 for MIG and DCI.

The functions are pure (codes and factors in, numbers out); :func:`evaluate`
draws the factor samples of one seed once and scores every representation on
the *same* samples, so differences between models are paired.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from thesis_rl.core.validation import check_field_types

Represent = Callable[[np.ndarray], np.ndarray]  # factor classes (N, 5) -> codes (N, d)


@dataclass(frozen=True)
class MetricConfig:
    """Sizes of the metric samples; defaults are the thesis's where it gives them, else
    disentanglement_lib's."""

    higgins_pairs: int = 64
    """L, image pairs averaged into one classifier input (Higgins et al. 2017a use 64; the thesis
    gives none)"""
    higgins_train: int = 10_000
    """classifier training points (disentanglement_lib's beta-VAE score)"""
    higgins_eval: int = 5_000
    """classifier evaluation points (disentanglement_lib)"""
    higgins_epochs: int = 300
    """classifier training epochs (Section 4.3.2, Fig. 4.11)"""
    higgins_hidden_size: int = 64
    """hidden units of the two-linear-layer MLP (not given in the thesis)"""
    higgins_learning_rate: float = 1e-3
    """Adam learning rate of the classifier (not given in the thesis)"""
    higgins_minibatch_size: int = 64
    """classifier minibatch (not given in the thesis)"""
    factorvae_batch: int = 64
    """images per FactorVAE vote (Kim & Mnih 2018)"""
    factorvae_train: int = 10_000
    """FactorVAE training votes (disentanglement_lib)"""
    factorvae_eval: int = 5_000
    """FactorVAE evaluation votes (disentanglement_lib)"""
    factorvae_prune: float = 0.05
    """latents whose standard deviation is below this are 'collapsed' and cannot be voted for
    (Kim & Mnih 2018; the threshold of disentanglement_lib's studies, on the standard deviation)"""
    n_samples: int = 10_000
    """uniform samples for MIG, DCI and the FactorVAE normalisation (disentanglement_lib)"""
    mig_bins: int = 20
    """histogram bins to discretise each code for MIG (disentanglement_lib)"""
    dci_trees: int = 50
    """random-forest trees per factor for the DCI importances"""
    seeds: int = 10
    """metric seeds (data sampling + classifier init), as Fig. 4.11's 10 runs"""

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        for name in (
            "higgins_pairs",
            "higgins_train",
            "higgins_eval",
            "higgins_epochs",
            "higgins_hidden_size",
            "higgins_minibatch_size",
            "factorvae_batch",
            "factorvae_train",
            "factorvae_eval",
            "mig_bins",
            "dci_trees",
            "seeds",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"MetricConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.n_samples < 10:
            raise ValueError(f"MetricConfig.n_samples must be >= 10, got {self.n_samples}")
        if self.higgins_learning_rate <= 0:
            raise ValueError(
                f"MetricConfig.higgins_learning_rate must be > 0, got {self.higgins_learning_rate}"
            )


# --------------------------------------------------------------------------- Higgins et al. (2017a)
def fixed_factor_pairs(rng: np.random.Generator, n_points: int, pairs: int, sizes: tuple[int, ...]):
    """Factor classes for ``n_points`` inputs of L = ``pairs`` pairs each, factor y fixed within a
    point.

    Returns f1, f2 (n_points * pairs, K) and y (n_points,)."""
    k = len(sizes)
    y = rng.integers(0, k, size=n_points)
    f1 = np.stack([rng.integers(0, s, size=n_points * pairs) for s in sizes], 1)
    f2 = np.stack([rng.integers(0, s, size=n_points * pairs) for s in sizes], 1)
    rows = np.arange(n_points * pairs)
    f2[rows, np.repeat(y, pairs)] = f1[
        rows, np.repeat(y, pairs)
    ]  # the fixed factor is shared in each pair
    return f1, f2, y


def higgins_inputs(z1: np.ndarray, z2: np.ndarray, pairs: int) -> np.ndarray:
    """``z_diff = (1/L) sum_l |z1_l - z2_l|`` per point: (n_points * L, d) -> (n_points, d)."""
    if z1.shape != z2.shape or z1.ndim != 2 or len(z1) % pairs:
        raise ValueError(
            f"z1, z2 must be equal (n_points * {pairs}, d) arrays, got {z1.shape} and {z2.shape}"
        )
    return np.abs(z1 - z2).reshape(-1, pairs, z1.shape[1]).mean(axis=1)


def higgins_classifier(
    x_train, y_train, x_eval, y_eval, n_factors: int, cfg: MetricConfig, seed: int
) -> dict:
    """Train the MLP of Section 4.3.2 (Linear-ReLU-Linear-softmax) on z_diff -> fixed factor.

    The thesis's "two linear layers, followed by a ReLU activation layer for each and a softmax"
    read literally would put a ReLU between the output layer and the softmax, which clips every
    negative logit to 0; we read it as the usual hidden-layer ReLU.

    Returns per-epoch cross-entropy on train and eval points (the curves of Fig. 4.11) and final
    accuracies.
    """
    g = torch.Generator().manual_seed(seed)
    d = x_train.shape[1]
    net = nn.Sequential(
        nn.Linear(d, cfg.higgins_hidden_size),
        nn.ReLU(),
        nn.Linear(cfg.higgins_hidden_size, n_factors),
    )
    with torch.no_grad():  # seeded init independent of the global torch RNG
        for p in net.parameters():
            p.uniform_(-1 / np.sqrt(p.shape[-1]), 1 / np.sqrt(p.shape[-1]), generator=g)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.higgins_learning_rate)
    xt, yt = (
        torch.as_tensor(x_train, dtype=torch.float32),
        torch.as_tensor(y_train, dtype=torch.long),
    )
    xe, ye = torch.as_tensor(x_eval, dtype=torch.float32), torch.as_tensor(y_eval, dtype=torch.long)
    ce = nn.CrossEntropyLoss()  # softmax output + cross-entropy
    train_ce, eval_ce = np.empty(cfg.higgins_epochs), np.empty(cfg.higgins_epochs)
    for epoch in range(cfg.higgins_epochs):
        perm = torch.randperm(len(xt), generator=g)
        for i in range(0, len(xt), cfg.higgins_minibatch_size):
            idx = perm[i : i + cfg.higgins_minibatch_size]
            opt.zero_grad()
            ce(net(xt[idx]), yt[idx]).backward()
            opt.step()
        with torch.no_grad():
            train_ce[epoch], eval_ce[epoch] = ce(net(xt), yt).item(), ce(net(xe), ye).item()
    with torch.no_grad():
        acc_t = (net(xt).argmax(1) == yt).float().mean().item()
        acc_e = (net(xe).argmax(1) == ye).float().mean().item()
    return {
        "train_ce": train_ce,
        "eval_ce": eval_ce,
        "train_accuracy": acc_t,
        "eval_accuracy": acc_e,
    }


# ---------------------------------------------------------------------- FactorVAE (Kim & Mnih 2018)
def fixed_factor_batches(
    rng: np.random.Generator, n_votes: int, batch: int, sizes: tuple[int, ...]
):
    """Factor classes (n_votes * batch, K) where factor y[v] takes one random value within vote
    v."""
    f = np.stack([rng.integers(0, s, size=n_votes * batch) for s in sizes], 1)
    y = rng.integers(0, len(sizes), size=n_votes)
    value = np.array([rng.integers(0, sizes[k]) for k in y], dtype=np.int64)
    rows = np.arange(n_votes * batch)
    f[rows, np.repeat(y, batch)] = np.repeat(value, batch)
    return f, y


def factorvae_score(
    z_votes: np.ndarray, y: np.ndarray, z_global: np.ndarray, n_train: int, prune: float = 0.05
) -> float:
    """FactorVAE score: accuracy on votes[n_train:] of the majority-vote classifier fit on
    votes[:n_train].

    ``z_votes`` (V, B, d) are the codes of each vote's batch, ``z_global`` (M, d) codes of uniform
    samples used to normalise each latent by its global std; a vote is the argmin of the normalised
    variance over the active latents, those whose global standard deviation is at least
    ``prune`` (as disentanglement_lib's ``_prune_dims``). With no active latent every vote is the
    same and the classifier predicts the most common factor (chance).
    """
    var = z_global.var(axis=0)  # (d,)
    active = np.sqrt(var) >= prune
    n_factors = int(y.max()) + 1 if len(y) else 1
    if not active.any():
        votes = np.zeros(len(y), dtype=np.int64)
    else:
        within = (z_votes[:, :, active] / np.sqrt(var[active])).var(axis=1)  # (V, d_active)
        votes = within.argmin(axis=1)
    table = np.zeros(
        (votes.max() + 1, max(n_factors, 5)), dtype=np.int64
    )  # (latent, factor) vote counts
    np.add.at(table, (votes[:n_train], y[:n_train]), 1)
    predict = table.argmax(axis=1)
    return float((predict[votes[n_train:]] == y[n_train:]).mean())


# --------------------------------------------------------------------------- MIG (Chen et al. 2018)
def discretise(z: np.ndarray, bins: int) -> np.ndarray:
    """Each column of z (N, d) into ``bins`` equal-width histogram bins, int (N, d)."""
    out = np.zeros(z.shape, dtype=np.int64)
    for j in range(z.shape[1]):
        edges = np.histogram(z[:, j], bins)[1]
        out[:, j] = np.digitize(z[:, j], edges[:-1])
    return out


def mutual_information(a: np.ndarray, b: np.ndarray) -> float:
    """Plug-in I(a; b) in nats of two integer label vectors."""
    _, ia = np.unique(a, return_inverse=True)
    _, ib = np.unique(b, return_inverse=True)
    joint = np.zeros((ia.max() + 1, ib.max() + 1))
    np.add.at(joint, (ia, ib), 1)
    p = joint / joint.sum()
    pa, pb = p.sum(1, keepdims=True), p.sum(0, keepdims=True)
    nz = p > 0
    return float((p[nz] * np.log(p[nz] / (pa @ pb)[nz])).sum())


def mig(z: np.ndarray, factors: np.ndarray, bins: int = 20) -> tuple[float, np.ndarray]:
    """MIG = mean_k (I(z_j*; v_k) - I(z_j'; v_k)) / H(v_k), top two latents j*, j' per factor k."""
    zd = discretise(z, bins)
    k = factors.shape[1]
    mi = np.array(
        [[mutual_information(zd[:, j], factors[:, f]) for f in range(k)] for j in range(z.shape[1])]
    )
    if mi.shape[0] < 2:  # one latent: the gap is its own information
        mi = np.vstack([mi, np.zeros((1, k))])
    h = np.array([mutual_information(factors[:, f], factors[:, f]) for f in range(k)])
    top = np.sort(mi, axis=0)[::-1]  # (d, K), descending per factor
    gaps = (top[0] - top[1]) / np.where(h > 0, h, 1.0)
    return float(gaps.mean()), gaps


# ------------------------------------------------------------------- DCI (Eastwood & Williams 2018)
def dci_disentanglement(z_train, f_train, z_test, f_test, trees: int = 50, seed: int = 0) -> dict:
    """DCI disentanglement D (and completeness C, informativeness = test accuracy) from
    random-forest importances R (d, K) (every split considers all latents, as gradient boosting in
    disentanglement_lib): D = sum_i rho_i (1 - H_K(P_i)), P_ij = R_ij / sum_k R_ik, rho_i = sum_j
    R_ij / sum R."""
    from sklearn.ensemble import RandomForestClassifier

    d, k = z_train.shape[1], f_train.shape[1]
    r = np.zeros((d, k))
    acc = np.zeros(k)
    for f in range(k):
        rf = RandomForestClassifier(
            n_estimators=trees, max_depth=8, max_features=None, random_state=seed, n_jobs=1
        )
        with (
            warnings.catch_warnings()
        ):  # small test sets: sklearn warns that 40 classes look like regression
            warnings.simplefilter("ignore", UserWarning)
            rf.fit(z_train, f_train[:, f])
        r[:, f] = rf.feature_importances_
        acc[f] = rf.score(z_test, f_test[:, f])
    total = r.sum()
    if total <= 0:  # a constant code: no latent is informative
        return {"disentanglement": 0.0, "completeness": 0.0, "informativeness": float(acc.mean())}
    p = r / np.maximum(r.sum(1, keepdims=True), 1e-12)
    h_k = -(p * np.log(np.where(p > 0, p, 1))).sum(1) / np.log(k)  # (d,)
    rho = r.sum(1) / total
    q = r / np.maximum(r.sum(0, keepdims=True), 1e-12)
    h_d = -(q * np.log(np.where(q > 0, q, 1))).sum(0) / np.log(max(d, 2))  # (K,)
    return {
        "disentanglement": float((rho * (1 - h_k)).sum()),
        "completeness": float((1 - h_d).mean()),
        "informativeness": float(acc.mean()),
    }


# --------------------------------------------------------------------- does a model keep the shape?
def shape_recovery(
    reconstruct: Callable[[np.ndarray], np.ndarray],
    factors: np.ndarray,
    dataset,
    shape_index: int = 0,
) -> dict[str, float | list[float]]:
    """Does a model's reconstruction keep the sprite's *shape*? A number for what a picture shows.

    For each factor row (N, K), render the image, reconstruct it with ``reconstruct`` (images
    (N, C, 64, 64) -> reconstructions in [0, 1] of the same shape), and render the same sprite in
    every shape with all other factors unchanged. The reconstruction is assigned the shape whose
    sprite is nearest in pixel MSE. Returns ``accuracy`` (chance 1/3 for dSprites' three shapes;
    a model that draws every sprite as a round blob scores the ellipse's share), ``per_shape``
    (accuracy for each true shape), ``confusion`` (true shape x assigned shape, row counts) and
    ``margin``: for each wrong shape w, (MSE(rec, w) - MSE(rec, true)) / MSE(true, w), averaged over
    rows and wrong shapes -- 1 for a perfect reconstruction, 0 for one halfway between the shapes,
    negative for one nearer a wrong shape. Accuracy alone is lenient (a blurred sprite of the right
    size is often still nearest its own shape); the margin says by how much. The true image scores
    1.0 on both by construction.
    """
    f = np.asarray(factors)
    if f.ndim != 2 or len(f) == 0:
        raise ValueError(f"factors must be a non-empty (N, K) array, got shape {f.shape}")
    n_shapes = int(dataset.factor_sizes[shape_index])
    x = dataset.images(f)  # (N, 1, 64, 64)
    rec = np.asarray(reconstruct(x), dtype=np.float64)
    if rec.shape != x.shape:
        raise ValueError(f"reconstruct returned shape {rec.shape}, expected {x.shape}")
    true = f[:, shape_index].astype(int)
    dist = np.empty((len(f), n_shapes))  # MSE(rec, sprite of shape k)
    gap = np.empty((len(f), n_shapes))  # MSE(true image, sprite of shape k)
    for k in range(n_shapes):
        g = f.copy()
        g[:, shape_index] = k
        alt = dataset.images(g).astype(np.float64)
        dist[:, k] = ((alt - rec) ** 2).reshape(len(f), -1).mean(1)
        gap[:, k] = ((alt - x) ** 2).reshape(len(f), -1).mean(1)
    pred = dist.argmin(1)
    d_true = dist[np.arange(len(f)), true][:, None]
    wrong = (np.arange(n_shapes)[None, :] != true[:, None]) & (
        gap > 0
    )  # identical sprites (rare) carry no margin
    margin = (
        float(((dist - d_true) / np.where(gap > 0, gap, 1))[wrong].mean())
        if wrong.any()
        else float("nan")
    )
    confusion = np.zeros((n_shapes, n_shapes), dtype=int)
    np.add.at(confusion, (true, pred), 1)
    per_shape = [float(confusion[k, k] / max(confusion[k].sum(), 1)) for k in range(n_shapes)]
    return {
        "accuracy": float((pred == true).mean()),
        "per_shape": per_shape,
        "confusion": confusion.tolist(),
        "margin": margin,
    }


# ----------------------------------------------------------------------------- representations
def ground_truth_encoder(sizes: tuple[int, ...]) -> Represent:
    """Sanity encoder: the factor class indices scaled to [0, 1], one latent per factor."""
    scale = 1.0 / np.maximum(np.asarray(sizes) - 1, 1)
    return lambda f: np.asarray(f, dtype=np.float64) * scale


def constant_encoder(dim: int = 10) -> Represent:
    """Sanity encoder: the same code for every image (carries no information)."""
    return lambda f: np.zeros((len(f), dim))


def noise_encoder(dim: int = 10, seed: int = 0) -> Represent:
    """Sanity encoder: Gaussian noise independent of the image (chance on every metric)."""
    rng = np.random.default_rng(seed)
    return lambda f: rng.standard_normal((len(f), dim))


def random_projection(dim: int = 10, seed: int = 0) -> Callable[[np.ndarray], np.ndarray]:
    """Images (N, C, 64, 64) -> a fixed Gaussian random projection of the pixels (N, dim)."""
    w = np.random.default_rng(seed).standard_normal((64 * 64, dim)) / 64.0
    return lambda x: x.reshape(len(x), -1)[:, : 64 * 64] @ w


def represent_all(
    reps: Mapping[str, Represent],
    factors: np.ndarray,
    chunk: int = 2000,
    dataset=None,
    image_reps: Mapping[str, Callable] | None = None,
) -> dict[str, np.ndarray]:
    """Codes of every representation for the same factors; images are rendered once per chunk and
    shared by all ``image_reps`` (name -> images -> codes)."""
    out: dict[str, list[np.ndarray]] = {n: [] for n in list(reps) + list(image_reps or {})}
    for i in range(0, len(factors), chunk):
        f = factors[i : i + chunk]
        for name, rep in reps.items():
            out[name].append(np.asarray(rep(f), dtype=np.float64))
        if image_reps:
            x = dataset.images(f)
            for name, enc in image_reps.items():
                out[name].append(np.asarray(enc(x), dtype=np.float64))
    return {n: np.concatenate(v) for n, v in out.items()}


# ----------------------------------------------------------------------------- all four, one seed
def evaluate(
    reps: Mapping[str, Represent],
    cfg: MetricConfig,
    seed: int,
    sizes: tuple[int, ...],
    dataset=None,
    image_reps: Mapping[str, Callable] | None = None,
) -> dict[str, dict]:
    """All four metrics for every representation, on one seed's shared factor samples."""
    rng = np.random.default_rng(seed)
    names = list(reps) + list(image_reps or {})
    enc = lambda f: represent_all(reps, f, dataset=dataset, image_reps=image_reps)  # noqa: E731
    n_pts, L = cfg.higgins_train + cfg.higgins_eval, cfg.higgins_pairs
    f1, f2, y = fixed_factor_pairs(rng, n_pts, L, sizes)
    fv, yv = fixed_factor_batches(
        rng, cfg.factorvae_train + cfg.factorvae_eval, cfg.factorvae_batch, sizes
    )
    fu = np.stack([rng.integers(0, s, size=cfg.n_samples) for s in sizes], 1)
    z1, z2, zv, zu = enc(f1), enc(f2), enc(fv), enc(fu)
    out = {}
    n_tr = int(0.8 * cfg.n_samples)
    for i, name in enumerate(names):
        t0 = time.perf_counter()
        x = higgins_inputs(z1[name], z2[name], L)
        h = higgins_classifier(
            x[: cfg.higgins_train],
            y[: cfg.higgins_train],
            x[cfg.higgins_train :],
            y[cfg.higgins_train :],
            len(sizes),
            cfg,
            seed=seed * 1000 + i,
        )
        zvv = zv[name].reshape(-1, cfg.factorvae_batch, zv[name].shape[1])
        fvae = factorvae_score(zvv, yv, zu[name], cfg.factorvae_train, cfg.factorvae_prune)
        m, gaps = mig(zu[name], fu, cfg.mig_bins)
        dci = dci_disentanglement(
            zu[name][:n_tr], fu[:n_tr], zu[name][n_tr:], fu[n_tr:], cfg.dci_trees, seed
        )
        out[name] = {
            "higgins": h,
            "factorvae": fvae,
            "mig": m,
            "mig_per_factor": gaps,
            **{f"dci_{k}": v for k, v in dci.items()},
            "seconds": time.perf_counter() - t0,
        }
    return out


# -------------------------------------------------------------------------- many seeds, tidy tables
SCORE_COLUMNS = (
    "representation",
    "seed",
    "higgins_accuracy",
    "higgins_train_accuracy",
    "factorvae",
    "mig",
    "dci_disentanglement",
    "dci_completeness",
    "dci_informativeness",
)
CURVE_COLUMNS = ("representation", "seed", "epoch", "train_ce", "eval_ce")


def evaluate_seeds(
    reps: Mapping[str, Represent],
    cfg: MetricConfig,
    sizes: tuple[int, ...],
    dataset=None,
    image_reps: Mapping[str, Callable] | None = None,
    seeds: range | None = None,
    progress: bool = False,
) -> tuple[dict[str, list], dict[str, list]]:
    """:func:`evaluate` over ``seeds`` (default ``range(cfg.seeds)``): a score table (one row per
    representation and seed) and a curve table (one row per representation, seed and classifier
    epoch)."""
    from tqdm import tqdm

    scores: dict[str, list] = {c: [] for c in SCORE_COLUMNS}
    curves: dict[str, list] = {c: [] for c in CURVE_COLUMNS}
    for seed in tqdm(
        seeds if seeds is not None else range(cfg.seeds), disable=not progress, desc="metric seeds"
    ):
        for name, r in evaluate(reps, cfg, seed, sizes, dataset, image_reps).items():
            row = {
                "representation": name,
                "seed": seed,
                "higgins_accuracy": r["higgins"]["eval_accuracy"],
                "higgins_train_accuracy": r["higgins"]["train_accuracy"],
                "factorvae": r["factorvae"],
                "mig": r["mig"],
                "dci_disentanglement": r["dci_disentanglement"],
                "dci_completeness": r["dci_completeness"],
                "dci_informativeness": r["dci_informativeness"],
            }
            for c in SCORE_COLUMNS:
                scores[c].append(row[c])
            n = len(r["higgins"]["train_ce"])
            curves["representation"] += [name] * n
            curves["seed"] += [seed] * n
            curves["epoch"] += list(range(1, n + 1))
            curves["train_ce"] += list(r["higgins"]["train_ce"])
            curves["eval_ce"] += list(r["higgins"]["eval_ce"])
    return scores, curves


def standard_representations(
    models: Mapping[str, object], sizes: tuple[int, ...], latent_dim: int = 10
):
    """The representations the chapter scores: the trained models' posterior means plus four sanity
    encoders."""
    from thesis_rl.representation.generative import encode

    reps = {
        "ground truth": ground_truth_encoder(sizes),
        "constant": constant_encoder(latent_dim),
        "noise": noise_encoder(latent_dim),
    }
    image_reps: dict[str, Callable] = {
        name: (lambda x, e=m.encoder: encode(e, x)) for name, m in models.items()
    }
    image_reps["random projection"] = random_projection(latent_dim)
    return reps, image_reps
