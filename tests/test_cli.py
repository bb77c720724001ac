"""The thesis-rl CLI: list, run (resume), sweep, claims; bad input exits 2 with a message."""

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from thesis_rl.core.results import RunFileError, checkpoint_of, load_run
from thesis_rl.core.stats import Estimate
from thesis_rl.repro import claims, cli, experiments, latent_runs, settings, sweep


def thesis_rl(*args, cwd=None, env=None):
    """Run the command line in a fresh interpreter, as a user would."""
    return subprocess.run(
        [sys.executable, "-m", "thesis_rl.repro.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, **(env or {})},
        timeout=300,
    )


@pytest.mark.parametrize(
    "text, seeds",
    [
        ("0-4", (0, 1, 2, 3, 4)),
        ("3", (3,)),
        ("0,3,7", (0, 3, 7)),
        ("0-2,9", (0, 1, 2, 9)),
        (" 5 - 6 ", (5, 6)),
    ],
)
def test_parse_seeds(text, seeds):
    assert cli.parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "4-1", "-1", "0-", "1,1", "0-2,2", "1.5"])
def test_parse_seeds_refuses_nonsense(text):
    with pytest.raises(argparse.ArgumentTypeError):
        cli.parse_seeds(text)


def test_list_shows_every_experiment(capsys):
    assert cli.main(["list", "--scale", "smoke"]) == 0
    out = capsys.readouterr().out
    for name in experiments.REGISTRY:
        assert name in out
    for name in settings.SETTINGS:  # the settings the chapters read
        assert name in out
    assert "pendulum" in out and "vae_beta4" in out  # variants are listed


def test_an_unwritable_out_dir_is_refused_before_any_run(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    args = ["run", "dyna_maze", "--scale", "smoke", "--seeds", "0", "--out-dir", str(blocker)]
    assert cli.main(args) == 2
    assert "cannot write run files" in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.json*"))


NEEDS = {e: "ch4_encoders" for e in ("ch4_fig49", "ch4_health", "ch4_drive")}  # reads its runs


def _smoke_run(name: str, out: Path, *extra: str) -> list[str]:
    """`thesis-rl run NAME --scale smoke --seeds 0` into ``out``, one worker, quiet."""
    return [
        "run",
        name,
        "--scale",
        "smoke",
        "--seeds",
        "0",
        *extra,
        "--out-dir",
        str(out),
        "--workers",
        "1",
        "--quiet",
    ]


@pytest.mark.parametrize("name", list(experiments.REGISTRY))
def test_every_experiment_runs_at_smoke_scale(name, tmp_path):
    # `thesis-rl run NAME --scale smoke` works for every registered experiment (its first variant)
    variant = next(iter(experiments.get(name).variants("smoke")))
    if name in NEEDS:  # an experiment that reads another's runs: that one first
        assert cli.main(_smoke_run(NEEDS[name], tmp_path)) == 0
    args = _smoke_run(name, tmp_path, "--variant", variant)
    assert cli.main(args) == 0
    (task,) = experiments.tasks(name, "smoke", (0,), tmp_path, [variant])
    assert sweep.is_done(task)
    assert not checkpoint_of(task.out).exists()  # a finished run leaves no checkpoint


def test_a_reading_of_an_arm_files_its_runs_under_its_own_name(tmp_path):
    # Fig. 4.9's Beta-policy reading of the VAE arm runs beside the arm's own runs, not over them
    assert cli.main(_smoke_run("ch4_encoders", tmp_path, "--variant", "vae")) == 0
    command = load_run(tmp_path / "ch4_encoders" / "vae_smoke_s0.json").meta["command"]
    assert command.startswith("thesis-rl run ch4_encoders ")  # not carracing_models' runner's
    frames = np.random.default_rng(0).integers(0, 256, (6, 64, 64, 3), dtype=np.uint8)
    report = latent_runs.encoder_summary(
        tmp_path / "ch4_encoders" / "vae_smoke_s0", [{"frames": frames}], stride=2
    )
    assert report["mse_ratio"] > 0 and 0 <= report["active_dims"] <= 16
    assert np.isnan(report["dis_share"]) and report["updates"] == 3  # a VAE, 3 smoke updates
    both = ("--variant", "vae", "--variant", "vae_beta")
    assert cli.main(_smoke_run("ch4_fig49", tmp_path, *both)) == 0
    store = tmp_path / "ch4_fig49"
    runs = {v: load_run(store / f"{v}_smoke_s0.json").meta for v in ("vae", "vae_beta")}
    policies = {v: meta["config"]["ppo"]["policy"] for v, meta in runs.items()}
    assert policies == {"vae": "gaussian", "vae_beta": "beta"}
    assert runs["vae"]["models"] == runs["vae_beta"]["models"]  # the same encoder
    # the chapter's reader finds both, and leaves out a run that is not there
    grid = latent_runs.load_grid(store, {"vae": (0, 1), "vae_beta": (0,)}, "smoke")
    assert {k: sorted(v) for k, v in grid.items()} == {"vae": [0], "vae_beta": [0]}
    (group,) = latent_runs.encoder_groups(grid["vae"], last=1)  # the one smoke encoder
    assert group.shape == (1,) and np.isfinite(group).all()
    shutil.copy(store / "vae_smoke_s0.json.gz", store / "vae_beta_smoke_s0.json.gz")
    with pytest.raises(RunFileError, match="policy"):  # a Gaussian run under the Beta's name
        latent_runs.load_grid(store, {"vae_beta": (0,)}, "smoke")


def test_the_blind_agent_reads_as_a_grid_arm_though_it_has_nothing_to_standardise(tmp_path):
    both = ("--variant", "state", "--variant", "blind")
    assert cli.main(_smoke_run("ch4_drive", tmp_path, *both)) == 0
    store = tmp_path / "ch4_drive"
    grid = latent_runs.load_grid(store, {"state": (0,), "blind": (0,)}, "smoke")
    assert {k: sorted(v) for k, v in grid.items()} == {"state": [0], "blind": [0]}
    shutil.copy(store / "blind_smoke_s0.json.gz", store / "state_smoke_s0.json.gz")
    with pytest.raises(RunFileError, match="arm"):  # the blind agent under the state's name
        latent_runs.load_grid(store, {"state": (0,)}, "smoke")


def test_a_metric_run_takes_the_sizes_its_variant_names(tmp_path):
    # dlib_sizes scores with disentanglement_lib's sizes: the variant's fields reach the config
    from thesis_rl.repro import runners

    assert cli.main(_smoke_run("dsprites", tmp_path, "--variant", "vae_beta1")) == 0
    stem = str(tmp_path / "dsprites" / "vae_beta1_smoke_s0")
    out = tmp_path / "m.json"
    params = {"scale": "smoke", "models": [stem], "higgins_train": 48, "variant": "x"}
    runners.run_dsprites_metrics(params, 0, out)
    assert load_run(out).meta["config"]["higgins_train"] == 48
    assert "vae_beta1_smoke_s0" in set(load_run(out).table["representation"])
    # a mapping names the models itself (the balanced VAE/GAN under its variant's name)
    runners.run_dsprites_metrics({"scale": "smoke", "models": {"mine": stem}}, 0, out)
    assert load_run(out).meta["models"] == [stem]
    assert "mine" in set(load_run(out).table["representation"])
    assert experiments.get("dsprites_metrics").default_seeds("paper", "dlib_sizes") == (0, 1)


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "ppo2"], "unknown experiment 'ppo2' (did you mean 'ppo'?)"),
        (["run", "dyna_maze", "--seeds", "4-1"], "invalid seed range '4-1'"),
        (["run", "dyna_maze", "--scale", "huge"], "invalid choice: 'huge'"),
        (["run", "dyna_maze", "--frobnicate"], "unrecognized arguments: --frobnicate"),
        (["run", "dyna_maze", "--workers", "0"], "expected a positive integer"),
        (["run", "dyna_maze", "--variant", "n7", "--scale", "smoke"], "has no variant(s) ['n7']"),
        (["sweep", "dyna_maze", "--address", "auto"], "--address needs --backend ray"),
        (["sweep", "dyna_maze", "--backend", "spark"], "invalid choice: 'spark'"),
        (["fly"], "invalid choice: 'fly'"),
        ([], "the following arguments are required"),
    ],
)
def test_bad_input_exits_2_with_a_message(tmp_path, capsys, args, message):
    argv = [*args, "--out-dir", str(tmp_path)] if args[:1] in (["run"], ["sweep"]) else args
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing was created


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "ppo2"], "unknown experiment 'ppo2'"),
        (["run", "dyna_maze", "--variant", "n7"], "has no variant(s)"),
    ],
)
def test_bad_input_in_a_real_process_prints_no_traceback(args, message):
    r = thesis_rl(*args)
    assert r.returncode == 2 and message in r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_run_writes_every_variant_and_seed_and_resumes(tmp_path, capsys):
    argv = [
        "run",
        "dyna_maze",
        "--scale",
        "smoke",
        "--seeds",
        "0-1",
        "--out-dir",
        str(tmp_path),
        "--workers",
        "1",
    ]
    assert cli.main(argv) == 0
    files = sorted((tmp_path / "dyna_maze").glob("*.json*"))
    assert [f.name for f in files] == sorted(
        f"n{n}_smoke_s{s}.json.gz" for n in (0, 5, 50) for s in (0, 1)
    )
    run = load_run(tmp_path / "dyna_maze" / "n50_smoke_s1.json")
    assert run.meta["seed"] == 1 and run.meta["config"]["planning_steps"] == 50
    assert run.meta["command"] == "thesis-rl run dyna_maze --scale smoke --seeds 1 --variant n50"
    (tmp_path / "dyna_maze" / "n0_smoke_s0.json.gz").unlink()  # as if the first run had been killed
    capsys.readouterr()
    assert cli.main(argv + ["--quiet"]) == 0
    assert "finished 1, skipped 5, failed 0" in capsys.readouterr().out
    assert cli.main(argv + ["--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert plan.count("done ") == 6
    # every variant's seed 0 before any variant's seed 1: a grid cut short stays balanced
    names = [line.split("/")[-1] for line in plan.splitlines()]
    assert names[:3] == [f"n{n}_smoke_s0.json.gz" for n in (0, 5, 50)]


def test_sweep_runs_a_grid_of_experiments_and_seeds(tmp_path):
    assert (
        cli.main(
            [
                "sweep",
                "dyna_maze",
                "bandit",
                "--scale",
                "smoke",
                "--seeds",
                "0,1",
                "--variant",
                "n5",
                "--variant",
                "fig5_3",
                "--out-dir",
                str(tmp_path),
                "--quiet",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    names = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*.json*"))
    assert names == [
        "bandit/fig5_3_smoke_s0.json.gz",
        "bandit/fig5_3_smoke_s1.json.gz",
        "dyna_maze/n5_smoke_s0.json.gz",
        "dyna_maze/n5_smoke_s1.json.gz",
    ]
    bandit = load_run(tmp_path / "bandit" / "fig5_3_smoke_s1.json")
    assert set(bandit.table["scheme"]) == {
        "static 0.001",
        "static 0.002",
        "static 0.003",
        "static 0.004",
        "static 0.005",
        "dynamic",
    }


def test_a_failed_run_exits_1_and_names_it(tmp_path, monkeypatch, capsys):
    # a PPO run on an environment that does not exist fails inside the worker; the CLI reports it
    tasks = experiments.tasks("dyna_maze", "smoke", (0,), tmp_path, ["n0"])
    bad = experiments.Task(
        "thesis_rl.repro.runners:run_ppo",
        0,
        {"env_id": "NoSuchEnv-v0", "scale": "smoke"},
        tmp_path / "ppo" / "broken.json",
    )
    args = argparse.Namespace(dry_run=False, out_dir=str(tmp_path), workers=1, quiet=True)
    assert cli._run_grid(tasks + [bad], args) == 1
    err = capsys.readouterr().err
    assert (
        "FAILED" in err
        and "broken.json" in err
        and "unknown gymnasium environment id 'NoSuchEnv-v0'" in err
    )


@pytest.mark.skipif(
    __import__("importlib").util.find_spec("ray") is not None, reason="ray is installed here"
)
def test_ray_backend_without_ray_names_the_extra(tmp_path):
    r = thesis_rl(
        "sweep",
        "dyna_maze",
        "--backend",
        "ray",
        "--scale",
        "smoke",
        "--seeds",
        "0",
        "--out-dir",
        str(tmp_path),
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "'ray' is not installed" in r.stderr and '".[ray]"' in r.stderr


def _record_claims(directory: Path):
    claims.record(
        claims.Claim(
            id="ch2.demo_effect",
            statement="planning helps a lot",
            source="Fig. 8.2",
            kind="ordering",
            measure="m",
            ours=Estimate(5.0, 1.0, 9.0, 10),
            scale="smoke",
        ),
        directory,
    )
    claims.record(
        claims.Claim(
            id="ch5.demo_size",
            statement="the rate is 0.3",
            source="Eq. 5.1",
            kind="magnitude",
            measure="m",
            ours=Estimate(0.1, 0.05, 0.2, 10),
            scale="paper",
            thesis_value=0.3,
        ),
        directory,
    )


def test_claims_prints_the_scorecard(tmp_path, capsys, monkeypatch):
    _record_claims(tmp_path)
    assert cli.main(["claims", "--dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "2 claims" in out and "== ch2" in out and "== ch5" in out
    assert "ch2.demo_effect  [REPRODUCED]" in out and "planning helps a lot" in out
    assert "ch5.demo_size  [SMALLER THAN CLAIMED]" in out and "thesis 0.3" in out
    assert cli.main(["claims", "--dir", str(tmp_path), "--format", "csv"]) == 0
    csv = capsys.readouterr().out.splitlines()
    assert csv[0].startswith("claim,source") and len(csv) == 3
    monkeypatch.setenv(claims.ENV_VAR, str(tmp_path))  # where make test / make book put them
    assert cli.main(["claims"]) == 0 and "ch5.demo_size" in capsys.readouterr().out


def test_claims_without_records_says_where_they_come_from(tmp_path, capsys):
    assert cli.main(["claims", "--dir", str(tmp_path / "none")]) == 1
    err = capsys.readouterr().err
    assert "no claim records" in err and "make test" in err


def test_the_console_script_is_installed():
    exe = Path(sys.executable).with_name("thesis-rl")
    if not exe.exists():
        pytest.skip(
            "the package was not installed with its console script (pip install -e . installs it)"
        )
    r = subprocess.run([str(exe), "list"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "dyna_maze" in r.stdout


def test_population_runs_write_the_separate_runs_files(tmp_path, capsys):
    import numpy as np

    base = ["run", "ppo", "--scale", "smoke", "--variant", "pendulum", "--quiet"]
    pop, alone = tmp_path / "pop", tmp_path / "alone"
    assert cli.main([*base, "--seeds", "0-2", "--population", "3", "--out-dir", str(pop)]) == 0
    assert "as 1 processes" in capsys.readouterr().err
    assert cli.main([*base, "--seeds", "2", "--out-dir", str(alone)]) == 0
    a = load_run(pop / "ppo" / "pendulum_smoke_s2.json")
    b = load_run(alone / "ppo" / "pendulum_smoke_s2.json")
    assert a.meta["runner"] == {"mode": "population", "size": 3}
    assert b.meta["runner"] == {"mode": "single", "size": 1}
    for k in a.table:
        if k != "wall_time_s":
            assert np.array_equal(np.asarray(a.table[k], float), np.asarray(b.table[k], float))
    assert sorted(p.name for p in (pop / "ppo").iterdir()) == [
        f"pendulum_smoke_s{s}.json.gz" for s in range(3)
    ]  # no checkpoint left behind


def test_populations_group_seeds_by_variant_and_leave_other_experiments_alone(tmp_path):
    todo = experiments.tasks("ppo", "smoke", [0, 1, 2], tmp_path) + experiments.tasks(
        "dyna_maze", "smoke", [0], tmp_path, ["n0"]
    )
    groups = experiments.populations(todo, 2)
    pop = [t for t in groups if t.experiment == experiments.POPULATION_TASK]
    assert sorted(len(t.params["seeds"]) for t in pop) == [1, 1, 1, 2, 2, 2]  # 3 envs x (2 + 1)
    assert {t.params["params"]["variant"] for t in pop} == {"pendulum", "hopper", "swimmer"}
    assert [t.experiment for t in groups if t not in pop] == [experiments.get("dyna_maze").fn]
    assert experiments.populations(todo, 1) == todo
    with pytest.raises(ValueError, match="positive integer"):
        experiments.populations(todo, 0)
