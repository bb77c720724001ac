"""Training a model of :mod:`~thesis_rl.representation.generative.model` with checkpoints that
resume exactly, and storing / loading a trained model for the chapters."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from thesis_rl.core.results import load_checkpoint, portable_command, run_stem, save_checkpoint
from thesis_rl.representation.generative.model import (
    GenerativeConfig,
    Model,
    build,
    current_field_names,
    kl_divergence,
    vae_step,
    vaegan_step,
)


@dataclass
class TrainResult:
    """What :func:`train` returns: the model and its loss history (one row per ``log_every`` steps).

    ``resumed_at`` lists the steps at which the training that made this model resumed from its
    checkpoint, in order ([] for a run that was never interrupted); ``exact_resume`` says whether
    every resume was exact (false only after resuming a checkpoint of the layout before exact
    resume, which did not record the thread count)."""

    model: Model
    history: dict[str, list[float]]
    wall_time_s: float
    resumed_at: list[int] = field(default_factory=list)
    exact_resume: bool = True
    evaluations: dict[str, list[float]] = field(default_factory=dict)
    """what ``train``'s ``evaluate`` returned, by column, with the updates done so far in
    ``step`` ({} when nothing was evaluated)"""
    evaluation_config: dict = field(default_factory=dict)
    """the ``config`` attribute of ``train``'s ``evaluate`` (its sizes and seed), where it has
    one"""


def _batch(data, n: int, rng: np.random.Generator) -> np.ndarray:
    if isinstance(data, np.ndarray):
        return data[rng.integers(0, len(data), size=n)]
    return data.sample(n, rng)[0]  # a dataset such as DSprites: fresh images every step


def data_fingerprint(data) -> dict:
    """What identifies the training data, so that a checkpoint is never resumed on other data.

    An array: its shape, dtype and SHA-256. A dataset with a ``fingerprint()`` method (such as
    :class:`thesis_rl.representation.latent.FrameDataset`): what that returns. Any other dataset
    (such as the generated :class:`~thesis_rl.representation.data.dsprites.DSprites`): its
    type, and its
    fields if it is a dataclass. The result is plain JSON (lists, not tuples)."""
    import hashlib
    import json

    if isinstance(data, np.ndarray):
        a = np.ascontiguousarray(data)
        fp = {
            "type": "ndarray",
            "shape": list(a.shape),
            "dtype": str(a.dtype),
            "sha256": hashlib.sha256(a.data).hexdigest(),
        }
    elif callable(getattr(data, "fingerprint", None)):
        fp = dict(data.fingerprint())
    else:
        fp = {"type": type(data).__qualname__}
        if dataclasses.is_dataclass(data):
            fp["fields"] = dataclasses.asdict(data)
    return json.loads(json.dumps(fp))


def _rng_states(rng: np.random.Generator) -> dict:
    """Every RNG a training step may draw from: the run's generator, torch's global CPU generator,
    and (for datasets that use them) Python's ``random`` and NumPy's legacy global state."""
    import random

    legacy = np.random.get_state(legacy=False)
    legacy["state"] = {**legacy["state"], "key": legacy["state"]["key"].tolist()}
    return {
        "rng": rng.bit_generator.state,
        "torch_rng": torch.get_rng_state(),
        "python_rng": random.getstate(),
        "numpy_global_rng": legacy,
    }


def _set_rng_states(rng: np.random.Generator, state: dict) -> None:
    """Restore what ``_rng_states`` saved (a checkpoint older than the last two keys lacks
    them)."""
    import random

    rng.bit_generator.state = state["rng"]
    torch.set_rng_state(state["torch_rng"])
    if "python_rng" in state:
        version, internal, gauss = state["python_rng"]
        random.setstate((version, tuple(internal), gauss))
    if "numpy_global_rng" in state:
        legacy = state["numpy_global_rng"]
        key = np.asarray(legacy["state"]["key"], dtype=np.uint32)
        np.random.set_state({**legacy, "state": {**legacy["state"], "key": key}})


def train(
    cfg: GenerativeConfig,
    data,
    *,
    seed: int = 0,
    run_path: str | os.PathLike | None = None,
    checkpoint_path: str | os.PathLike | None = None,
    checkpoint_every: int = 1000,
    progress: bool | None = None,
    scale: str | None = None,
    command: str | None = None,
    heldout: np.ndarray | None = None,
    evaluate: Callable[[Model], Mapping[str, float]] | None = None,
    evaluate_every: int = 0,
    on_evaluation: Callable[[dict[str, list[float]]], None] | None = None,
) -> TrainResult:
    """Train ``cfg.model`` for ``cfg.total_steps`` updates on ``data`` (an array (N, C, 64, 64) or a
    dataset with ``sample(n, rng)``); resumes from ``checkpoint_path`` if it exists and saves to it
    every ``checkpoint_every`` steps and at the end.

    Resuming is exact: a run killed at any point and resumed gives, on the CPU, the same loss
    history and weights bit for bit as one never interrupted. The checkpoint holds the networks
    (with their batch-norm statistics), the optimisers, every RNG (``_rng_states``), the
    history, the data's :func:`data_fingerprint` and torch's thread count, which changes the
    order of the sums in the convolutions: a resumed run goes on with the thread count it was
    started with (with a warning if the caller's differs) and restores the caller's at the end.
    The VAE/GAN's balance rule keeps no state between steps
    (:func:`~thesis_rl.representation.generative.balance` sees only the
    current batch), so there is nothing else to save.

    A checkpoint may be resumed with a larger or smaller ``total_steps`` (to extend or cut short
    a run; an extended run's history is then the same as one trained that long in one go); every
    other field, the seed and the data must match. A checkpoint's config is read through
    :func:`~thesis_rl.representation.generative.current_field_names`, so one written
    before the fields were renamed (``lr``, ``batch_size``, ``steps``) resumes too. The steps at
    which the run resumed are in the result's ``resumed_at``; ``exact_resume`` is false if one of
    them resumed a checkpoint written before this layout (which is resumed all the same).

    ``heldout`` (images (M, C, 64, 64) in [0, 1], never trained on) adds two columns to every
    history row, from :func:`heldout_scores`: the pixel MSE of their reconstructions from the
    posterior mean (``heldout_mse``) and their mean KL (``heldout_kl``). The same measure for
    both models, so that :func:`plateau` judges a VAE and a VAE/GAN alike; it draws no random
    numbers and leaves the batch-norm statistics alone, so it changes nothing in the training.

    ``evaluate(model)`` (with ``evaluate_every`` > 0) scores the model before the first update
    and after every ``evaluate_every`` updates and the last, into the result's ``evaluations``
    (a column ``step`` of updates done, ``wall_time_s`` of training so far, and one per key it
    returns): a disentanglement score
    against steps, say. It runs under ``torch.no_grad`` with the networks in eval mode and must
    draw from no generator the training uses (its own seeded one), so that it too changes
    nothing in the training; its rows are checkpointed with the run. ``on_evaluation``, if
    given, sees every column so far after each row (to store a long run's progress as it goes).

    ``run_path`` (``<stem>.json.gz``) stores the trained model with :func:`save_trained` (the
    weights at ``<stem>.pt``), labelled with ``scale`` and ``command``; the keywords
    ``run_path``, ``checkpoint_path``, ``progress`` and ``scale`` are those of every ``train``
    of the library (:func:`thesis_rl.rl.ppo.train`)."""
    import warnings

    from tqdm import tqdm

    from thesis_rl.core.seeding import seed_everything

    rng = seed_everything(seed)
    m = build(cfg)
    history: dict[str, list[float]] = {}
    resumed_at: list[int] = []
    exact = True
    start, t0 = 0, time.perf_counter()
    evaluations: dict[str, list[float]] = {}
    activity = {"steps": 0.0, "dis": 0.0, "dec": 0.0}  # VAE/GAN steps, and which networks stepped
    caller_threads = threads = torch.get_num_threads()
    state = load_checkpoint(checkpoint_path) if checkpoint_path else None
    fingerprint = data_fingerprint(data) if checkpoint_path else None
    if state is not None:
        try:
            saved = current_field_names(state["cfg"])  # a checkpoint of the old names too
        except ValueError as exc:
            raise ValueError(
                f"{checkpoint_path}: checkpoint is for another config ({exc}); delete it or pass "
                "another path"
            ) from exc
        same = {k: v for k, v in saved.items() if k != "total_steps"} == {
            k: v for k, v in dataclasses.asdict(cfg).items() if k != "total_steps"
        }
        if not same or state["seed"] != seed:
            raise ValueError(
                f"{checkpoint_path}: checkpoint is for another config or seed; delete it or pass "
                "another path"
            )
        if state.get("data", fingerprint) != fingerprint:
            raise ValueError(
                f"{checkpoint_path}: checkpoint was trained on other data ({state['data']}, now "
                f"{fingerprint}); delete it or pass another path"
            )
        if state["step"] > cfg.total_steps:
            raise ValueError(
                f"{checkpoint_path}: checkpoint is at step {state['step']}, "
                f"beyond total_steps={cfg.total_steps}"
            )
        for k, net in m.networks().items():
            net.load_state_dict(state["nets"][k])
            m.optimisers[k].load_state_dict(state["opts"][k])
        _set_rng_states(rng, state)
        start, history = state["step"], state["history"]
        evaluations = state.get("evaluations", {})
        activity = dict(state.get("activity", activity))
        resumed_at = [*state.get("resumed_at", []), start]
        exact = bool(state.get("exact_resume", "threads" in state))  # an older layout: unknown
        t0 -= state.get("wall_time_s", 0.0)  # wall time accumulates over resumed segments
        last = history.get("step", [])
        if (
            start < cfg.total_steps
            and last
            and last[-1] == start - 1
            and (start - 1) % cfg.log_every
        ):
            # the final row of a shorter run, which a run of these steps does not log
            history = {k: v[:-1] for k, v in history.items()}
        threads = state.get("threads", threads)
        if threads != caller_threads:
            warnings.warn(
                f"{checkpoint_path}: resuming on {threads} torch threads, as the run was started "
                f"(not {caller_threads}), so that it gives the same numbers",
                RuntimeWarning,
                stacklevel=2,
            )
            torch.set_num_threads(threads)
    if evaluate_every < 0:
        raise ValueError(f"evaluate_every must be >= 0, got {evaluate_every}")

    def score(done: int) -> None:
        if evaluate is None or not evaluate_every:
            return
        for net in m.networks().values():
            net.eval()
        with torch.no_grad():
            row = {"step": float(done), **{k: float(v) for k, v in evaluate(m).items()}}
        row["wall_time_s"] = time.perf_counter() - t0  # of training so far, over every resume
        for net in m.networks().values():
            net.train()
        rows = len(evaluations.get("step", []))
        for k, v in row.items():  # a column new to a resumed run reads NaN on the rows before
            evaluations.setdefault(k, [float("nan")] * rows).append(v)
        if on_evaluation is not None:
            on_evaluation(evaluations)

    step_fn = vaegan_step if cfg.model == "vaegan" else vae_step
    for net in m.networks().values():
        net.train()
    done = evaluations.get("step", [])
    if done and done[-1] == start < cfg.total_steps and start % max(evaluate_every, 1):
        # the final row of a shorter run, which a run of these steps does not evaluate
        evaluations = {k: v[:-1] for k, v in evaluations.items()}
    if start == 0 and cfg.total_steps:
        score(0)
    show = progress if progress is not None else (os.isatty(2) and cfg.total_steps >= 500)
    try:
        for step in tqdm(
            range(start, cfg.total_steps),
            initial=start,
            total=cfg.total_steps,
            disable=not show,
            desc=cfg.model,
        ):
            x = torch.from_numpy(
                np.ascontiguousarray(_batch(data, cfg.minibatch_size, rng), dtype=np.float32)
            )
            log_row = step % cfg.log_every == 0 or step == cfg.total_steps - 1
            # a VAE/GAN's logged rows also say how much of the decoder's gradient D carries
            logs = (
                step_fn(m, x, grad_share=True)
                if log_row and cfg.model == "vaegan"
                else step_fn(m, x)
            )
            if "update_dis" in logs:  # the VAE/GAN: which networks stepped, over every step
                activity["steps"] += 1
                activity["dis"] += logs["update_dis"]
                activity["dec"] += logs["update_dec"]
            if log_row:
                row = {"step": float(step), **logs}
                if heldout is not None and len(heldout):
                    row.update(heldout_scores(m, heldout))
                    for net in m.networks().values():
                        net.train()
                if activity["steps"]:  # running counts over every step (the encoder always steps)
                    row["dis_updates"], row["dec_updates"] = activity["dis"], activity["dec"]
                rows = len(history.get("step", []))
                for k, v in row.items():  # a column new to a resumed run: NaN on earlier rows
                    history.setdefault(k, [float("nan")] * rows).append(v)
            last_step = step == cfg.total_steps - 1
            if evaluate_every and ((step + 1) % evaluate_every == 0 or last_step):
                score(step + 1)
            if checkpoint_path and ((step + 1) % checkpoint_every == 0 or last_step):
                save_checkpoint(
                    checkpoint_path,
                    {
                        "cfg": dataclasses.asdict(cfg),
                        "seed": seed,
                        "step": step + 1,
                        "history": history,
                        "wall_time_s": time.perf_counter() - t0,
                        **_rng_states(rng),
                        "nets": {k: n.state_dict() for k, n in m.networks().items()},
                        "opts": {k: o.state_dict() for k, o in m.optimisers.items()},
                        "data": fingerprint,
                        "threads": threads,
                        "resumed_at": resumed_at,
                        "exact_resume": exact,
                        "activity": dict(activity),
                        "evaluations": evaluations,
                    },
                )
    finally:
        torch.set_num_threads(caller_threads)
    for net in m.networks().values():
        net.eval()
    result = TrainResult(m, history, time.perf_counter() - t0, resumed_at, exact, evaluations)
    if evaluations and isinstance(getattr(evaluate, "config", None), Mapping):
        result.evaluation_config = dict(evaluate.config)
    if run_path is not None:
        from thesis_rl.core.scale import get_scale

        stem = run_stem(run_path)
        save_trained(
            result,
            stem,
            seed=seed,
            scale=get_scale(scale),
            command=command if command is not None else portable_command(),
        )
    return result


def save_trained(
    result: TrainResult, stem: str | os.PathLike, *, seed: int, scale: str, command: str
) -> None:
    """Store a trained model for the chapter: ``<stem>.pt`` (encoder + decoder weights) and
    ``<stem>.json.gz`` (loss history and provenance, via :func:`thesis_rl.core.results.save_run`;
    its meta also names the weights file, lists the steps at which training resumed from a
    checkpoint, ``resumed_at`` ([] for a run never interrupted), and says whether every resume
    was exact, ``exact_resume``)."""
    from thesis_rl.core.results import file_sha256, save_run

    m = result.model

    def half(net: nn.Module) -> dict[str, torch.Tensor]:  # float16 halves the file
        return {k: v.half() if v.is_floating_point() else v for k, v in net.state_dict().items()}

    weights = save_checkpoint(
        f"{stem}.pt",
        {
            "cfg": dataclasses.asdict(m.cfg),
            "seed": seed,
            "encoder": half(m.encoder),
            "decoder": half(m.decoder),
        },
    )
    save_run(
        f"{stem}.json.gz",
        result.history,
        config=m.cfg,
        seed=seed,
        scale=scale,
        wall_time_s=result.wall_time_s,
        command=command,
        extra={
            "weights": f"{os.path.basename(stem)}.pt",
            "weights_sha256": file_sha256(weights),
            "resumed_at": [int(s) for s in result.resumed_at],
            "exact_resume": bool(result.exact_resume),
            **({"evaluations": result.evaluations} if result.evaluations else {}),
            **({"evaluation_config": result.evaluation_config} if result.evaluation_config else {}),
        },
    )


def load_trained(stem: str | os.PathLike) -> Model:
    """The model stored by :func:`save_trained` (encoder and decoder, in eval mode).

    Its saved config is read with :meth:`GenerativeConfig.from_dict`, so the models stored
    before the fields were renamed load too; a config with a field the class does not know is a
    ``ValueError`` naming the file and the field."""
    from thesis_rl.core.results import RunFileError, load_run

    load_run(f"{stem}.json.gz")  # validates provenance and checksum (a plain .json too)
    state = load_checkpoint(f"{stem}.pt")
    if state is None:
        raise RunFileError(
            f"{stem}.pt: no such weights file (regenerate with the command in {stem}.json.gz)"
        )
    try:
        cfg = GenerativeConfig.from_dict(state["cfg"])
    except ValueError as exc:
        raise ValueError(f"{stem}.pt: its saved config does not fit this library: {exc}") from exc
    m = build(cfg)
    m.encoder.load_state_dict(
        {k: v.float() if v.is_floating_point() else v for k, v in state["encoder"].items()}
    )
    m.decoder.load_state_dict(
        {k: v.float() if v.is_floating_point() else v for k, v in state["decoder"].items()}
    )
    m.encoder.eval()
    m.decoder.eval()
    return m


def update_shares(history: dict[str, list[float]]) -> dict[str, np.ndarray]:
    """From a VAE/GAN's history: for each logged row, the share of the steps since the previous
    row in which the discriminator and the decoder stepped (the encoder steps every time).

    A history written before the running counts were logged (``dis_updates``, ``dec_updates``)
    gives, per row, whether the network stepped at the logged step itself (0 or 1): a sample of
    one step per row."""
    if "dis_updates" not in history:
        return {net: np.asarray(history[f"update_{net}"], float) for net in ("dis", "dec")}
    steps = np.asarray(history["step"], float) + 1  # steps done at each row
    out = {}
    for net in ("dis", "dec"):
        counts = np.asarray(history[f"{net}_updates"], float)
        out[net] = np.diff(counts, prepend=0.0) / np.diff(steps, prepend=0.0)
    return out


@torch.no_grad()
def heldout_scores(m: Model, images: np.ndarray, batch: int = 250) -> dict[str, float]:
    """The pixel MSE of the reconstructions of ``images`` (M, C, 64, 64) from their posterior
    means, and their mean KL(q(z|x) || N(0, I)) in nats, with the networks in eval mode (which
    they are left in)."""
    m.encoder.eval()
    m.decoder.eval()
    sq = kl = 0.0
    for i in range(0, len(images), batch):
        x = torch.from_numpy(np.ascontiguousarray(images[i : i + batch], dtype=np.float32))
        mu, logvar = m.encoder(x)
        sq += float((torch.sigmoid(m.decoder(mu)) - x).pow(2).sum())
        kl += float(kl_divergence(mu, logvar).sum())
    return {"heldout_mse": sq / images[0].size / len(images), "heldout_kl": kl / len(images)}


def plateau(
    history: dict[str, list[float]], key: str = "heldout_mse", tolerance: float = 0.02
) -> dict[str, float | bool]:
    """Has a training run reached its plateau? A least-squares line through ``history[key]`` over
    the last quarter of the logged steps: ``fall`` is how much it falls over that quarter,
    relative to the line's value at the quarter's start (0.05 = 5 %), ``per_1000`` the same per
    1,000 steps, and ``reached`` says whether the fall is below ``tolerance`` (2 %: the
    plateau of a run that keeps improving by less than that over its last quarter)."""
    if key not in history:
        raise KeyError(f"the history has no {key!r} column (train with heldout= images)")
    steps = np.asarray(history["step"], float)
    y = np.asarray(history[key], float)
    last = steps >= steps[-1] - 0.25 * (steps[-1] - steps[0])
    if last.sum() < 3:
        raise ValueError(f"need at least 3 logged rows in the last quarter, got {last.sum()}")
    slope, intercept = np.polyfit(steps[last], y[last], 1)
    start, span = steps[last][0], steps[last][-1] - steps[last][0]
    level = slope * start + intercept
    fall = float(-slope * span / level)
    return {
        "fall": fall,
        "per_1000": float(-slope * 1000 / level),
        "reached": bool(fall < tolerance),
    }
