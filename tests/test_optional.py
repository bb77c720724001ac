"""A missing optional dependency (ray, stable-baselines3, openTSNE) gives a message naming the
extra."""

import sys

import pytest

from thesis_rl.core.optional import EXTRAS, MissingDependency, require


@pytest.fixture
def hide(monkeypatch):
    """Make importing NAME fail as if the package were not installed (a ``None`` entry in
    ``sys.modules`` makes both ``import`` and ``importlib.import_module`` raise
    ModuleNotFoundError)."""

    def _hide(name):
        for mod in [m for m in sys.modules if m.startswith(name + ".")]:
            monkeypatch.delitem(sys.modules, mod)
        monkeypatch.setitem(sys.modules, name, None)

    return _hide


@pytest.mark.parametrize(
    "module, extra, pip_name",
    [
        ("ray", "ray", "ray"),
        ("stable_baselines3", "bench", "stable-baselines3"),
        ("openTSNE", "tsne", "openTSNE"),
    ],
)
def test_missing_optional_dependency_names_the_extra(hide, module, extra, pip_name):
    hide(module)
    with pytest.raises(MissingDependency) as info:
        require(module, feature="this feature")
    msg = str(info.value)
    assert f"{pip_name!r} is not installed (needed for this feature)" in msg
    assert f"'{extra}' extra" in msg and f'-e ".[{extra}]"' in msg
    assert isinstance(info.value, ImportError)


def test_every_extra_named_exists_in_pyproject():
    import tomllib
    from pathlib import Path

    extras = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    for module, extra in EXTRAS.items():
        assert extra in extras, f"{module}: extra {extra!r} is not in pyproject.toml"


def test_present_module_is_returned():
    import json

    assert require("json", "none") is json


def test_unknown_module_without_extra_is_a_programming_error():
    with pytest.raises(ValueError, match="no extra is known"):
        require("left_pad")


def test_ray_backend_names_the_extra_when_ray_is_missing(hide, tmp_path):
    from thesis_rl.repro import experiments
    from thesis_rl.repro.sweep import run_sweep

    hide("ray")
    tasks = experiments.tasks("dyna_maze", "smoke", (0,), tmp_path, ["n0"])
    with pytest.raises(MissingDependency, match=r"'ray' extra"):
        run_sweep(tasks, backend="ray", progress=False)
    assert not any(tmp_path.rglob("*.json"))
