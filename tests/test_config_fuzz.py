"""Config fuzzing: every config dataclass takes any value for any field, or refuses it with a
``ValueError`` that names the field -- never a ``TypeError``, ``OverflowError`` or worse."""

import dataclasses
import importlib
import inspect
import pkgutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import thesis_rl


def _config_classes():
    """Every frozen config dataclass of the library: the classes named *Config or *Experiment, and
    Scheme."""
    out = {}
    for mod in pkgutil.walk_packages(thesis_rl.__path__, "thesis_rl."):
        if mod.name.endswith(
            ("cli", "__main__", "experiments", "sweep")
        ):  # registries, not configs
            continue
        m = importlib.import_module(mod.name)
        for name, obj in vars(m).items():
            if (
                inspect.isclass(obj)
                and dataclasses.is_dataclass(obj)
                and obj.__module__ == m.__name__
                and (name.endswith(("Config", "Experiment")) or name == "Scheme")
            ):
                out[f"{m.__name__}.{name}"] = obj
    return out


CONFIGS = _config_classes()
_REQUIRED = {
    "Scheme": dict(name="s", base_lr=0.1)
}  # the one config without defaults for every field


def test_every_known_config_is_fuzzed():
    names = {k.rsplit(".", 1)[1] for k in CONFIGS}
    assert {
        "PPOConfig",
        "GenerativeConfig",
        "DynaQConfig",
        "DynaMazeExperiment",
        "BanditConfig",
        "Scheme",
        "NonstationaryConfig",
        "MetricConfig",
    } <= names, names


ANY = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.none(),
    st.text(max_size=8),
    st.sampled_from(["vae", "vaegan", "blocking", "shortcut", "gaussian", "Pendulum-v1", ""]),
    st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    st.lists(st.floats(-1, 2), max_size=4).map(tuple),
    st.lists(st.integers(-3, 60), max_size=4).map(tuple),
    st.lists(st.integers(0, 5), max_size=3),
    st.builds(np.float32, st.floats(-10, 10, width=32)),
    st.builds(np.int64, st.integers(-10, 10**6)),
    st.just(object()),
)


def _values_near_defaults(cls):
    """Valid-looking perturbations too: each field's default scaled, negated, +-1, so range checks
    are hit."""
    fields = [f for f in dataclasses.fields(cls) if f.name not in _REQUIRED.get(cls.__name__, {})]
    numeric = []
    for f in fields:
        d = f.default
        if isinstance(d, (int, float)) and not isinstance(d, bool):
            numeric += [d * k for k in (-1, 0, 0.5, 2, 1000)] + [d + 1, d - 1]
    return st.sampled_from(numeric) if numeric else st.nothing()


@pytest.mark.parametrize("qualname", sorted(CONFIGS))
def test_config_accepts_or_names_the_field(qualname):
    cls = CONFIGS[qualname]
    base = _REQUIRED.get(cls.__name__, {})
    names = [f.name for f in dataclasses.fields(cls)]

    @settings(
        max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None
    )
    @given(data=st.data())
    def check(data):
        n = data.draw(st.integers(1, 3), label="fields changed")
        chosen = data.draw(
            st.lists(st.sampled_from(names), min_size=n, max_size=n, unique=True), label="fields"
        )
        kwargs = dict(base)
        for name in chosen:
            kwargs[name] = data.draw(st.one_of(ANY, _values_near_defaults(cls)), label=name)
        try:
            cls(**kwargs)
        except ValueError as exc:
            msg = str(exc)
            # the message names a field; when one field was changed it must be that one (cross-field
            # rules such as horizon >= minibatch_size name both fields)
            assert any(name in msg for name in chosen), (
                f"{cls.__name__}({kwargs}): {msg!r} names no changed field"
            )
        # any other exception type propagates and fails the test

    check()


@pytest.mark.parametrize("qualname", sorted(CONFIGS))
def test_defaults_are_valid(qualname):
    cls = CONFIGS[qualname]
    cls(**_REQUIRED.get(cls.__name__, {}))


def test_a_wrong_type_is_a_value_error_naming_the_field():
    from thesis_rl.rl.ppo import PPOConfig

    with pytest.raises(ValueError, match=r"PPOConfig\.gamma must be a real number, got '0.9'"):
        PPOConfig(gamma="0.9")
    with pytest.raises(ValueError, match=r"PPOConfig\.learning_rate must be a finite number"):
        PPOConfig(learning_rate=float("nan"))
    with pytest.raises(ValueError, match=r"horizon"):
        PPOConfig(horizon=True)
