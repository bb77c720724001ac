"""Hostile files and faults: each gets a one-line error naming the file, or the right behaviour,
and nothing is lost.

Run files and claim records are validated against their schemas (core/schema.py); done means
every artefact of a run checks out; one process per run; full disks and bad seeds are refused
before any work; the command line ends quietly in a pipe and reports its version; files follow
the umask; run files record portable commands.
"""

import gzip
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from thesis_rl.core import results, schema
from thesis_rl.core.results import RunFileError, load_run, save_run
from thesis_rl.core.stats import Estimate
from thesis_rl.repro import claims, cli
from thesis_rl.repro.sweep import Task, is_done, run_sweep

TESTS = Path(__file__).parent
ROOT = TESTS.parent


def _task(tmp_path, fn="count", seed=0, **params):
    log = tmp_path / "log.txt"
    return Task(f"sweep_fixtures:{fn}", seed, {"log": str(log), **params}, tmp_path / "r.json.gz")


def _ran(tmp_path) -> int:
    log = tmp_path / "log.txt"
    return len(log.read_text().split()) if log.exists() else 0


def _run_file(tmp_path, name="r.json") -> Path:
    return save_run(tmp_path / name, {"x": [1.0, 2.0]}, config={}, seed=0, scale="smoke")


def _rewrite(path: Path, edit) -> None:
    """Apply ``edit`` to the run file's document and store it with a *valid* checksum."""
    doc = json.loads(gzip.decompress(path.read_bytes()))
    edit(doc)
    doc["sha256"] = results._checksum(doc["meta"], doc["table"])
    path.write_bytes(results.compressed(json.dumps(doc)))


# ----------------------------------------------------------------------------- done = usable
def test_a_run_whose_weights_were_deleted_is_not_done_and_runs_again(tmp_path):
    task = _task(tmp_path, "with_weights")
    assert not run_sweep([task], workers=1, progress=False).failed
    assert is_done(task) and _ran(tmp_path) == 1
    Path(f"{results.run_stem(task.out)}.pt").unlink()  # the run file kept, the .pt gone
    assert not is_done(task)
    report = run_sweep([task], workers=1, progress=False)
    assert report.finished == [str(task.out)] and not report.set_aside  # rerun, json not moved
    assert is_done(task) and _ran(tmp_path) == 2


def test_weights_that_do_not_match_their_checksum_are_not_done(tmp_path):
    task = _task(tmp_path, "with_weights")
    run_sweep([task], workers=1, progress=False)
    Path(f"{results.run_stem(task.out)}.pt").write_bytes(b"damaged")
    with pytest.raises(RunFileError, match=r"r\.pt: checksum mismatch"):
        results.check_artefacts(load_run(task.out))
    assert not is_done(task)


def test_a_finished_runs_leftover_checkpoint_is_removed(tmp_path):
    # a population member that finished before its population was resumed with fewer members
    task = _task(tmp_path)
    run_sweep([task], workers=1, progress=False)
    ckpt = results.checkpoint_of(task.out)
    ckpt.write_bytes(b"x" * 1000)
    run_sweep([task], workers=1, progress=False)
    assert not ckpt.exists() and _ran(tmp_path) == 1


# ----------------------------------------------------------------------------- hostile run files
def _hostile_run_files(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    huge_int = _run_file(tmp_path, "huge_int.json")
    text = gzip.decompress(huge_int.read_bytes()).decode()
    huge_int.write_bytes(results.compressed(text.replace('"seed": 0', '"seed": ' + "9" * 5000)))
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(schema.RUN_FILE_MAX_BYTES + 1)
    bomb = tmp_path / "bomb.json.gz"  # 128 kB that inflate beyond the bound
    bomb.write_bytes(gzip.compress(b" " * (schema.RUN_FILE_MAX_BYTES + 1), mtime=0))
    not_gzip = tmp_path / "not_gzip.json.gz"
    not_gzip.write_text('{"format": "thesis-rl-run"}')
    cases = {"deep": deep, "huge_int": huge_int, "big": big, "bomb": bomb, "not_gzip": not_gzip}
    edits = {
        "meta_list": lambda d: d.__setitem__("meta", [1, 2]),
        "text_in_numbers": lambda d: d["table"]["x"].__setitem__(1, "oops"),
        "nan": lambda d: d["table"]["x"].__setitem__(1, float("nan")),
        "inf": lambda d: d["table"]["x"].__setitem__(1, float("inf")),
        "seed_2_64": lambda d: d["meta"].__setitem__("seed", 2**64),
        "bool_in_numbers": lambda d: d["table"]["x"].__setitem__(0, True),
    }
    for name, edit in edits.items():
        path = _run_file(tmp_path, f"{name}.json")
        _rewrite(path, edit)
        cases[name] = path
    return cases


def test_hostile_run_files_give_one_error_naming_the_file(tmp_path):
    for name, path in _hostile_run_files(tmp_path).items():
        with pytest.raises(RunFileError) as err:
            load_run(path)
        message = str(err.value)
        assert message.startswith(str(path)) and "\n" not in message, (name, message)


def test_a_hostile_run_file_is_moved_aside_and_its_run_redone(tmp_path):
    for name in ("deep", "huge_int", "text_in_numbers", "nan"):
        folder = tmp_path / name
        folder.mkdir()
        task = _task(folder)
        src = _hostile_run_files(folder)[name]
        src.rename(task.out)
        report = run_sweep([task], workers=1, progress=False)
        assert report.set_aside and report.finished == [str(task.out)], name
        assert is_done(task) and Path(f"{task.out}.corrupt").exists()


def test_what_the_library_writes_fits_the_schema(tmp_path):
    path = save_run(
        tmp_path / "ok.json",
        {"a": [1, 2], "b": [0.5, float("nan")], "c": ["x", "y"]},
        config={"lr": 1e-3},
        seed=2**32 - 1,
        scale="book",
    )
    assert load_run(path).table["b"][1] != load_run(path).table["b"][1]  # nan round-trips
    assert schema.SCALES == __import__("thesis_rl.core.scale").core.scale.SCALES


def test_every_stored_run_file_fits_the_schema():
    stored = [
        p
        for p in sorted((ROOT / "data").rglob("*.json.gz"))
        if json.loads(gzip.decompress(p.read_bytes())).get("format") == results.FORMAT
    ]
    plain = [p for p in (ROOT / "data").rglob("*.json") if "thesis-rl-run" in p.read_text()]
    assert not plain, f"run files stored uncompressed (tools/compress_runs.py): {plain}"
    assert len(stored) > 300
    for path in stored:
        run = load_run(path)
        results.check_artefacts(run)  # every weights file named is there and matches


# ----------------------------------------------------------------------------- claim records
def _claim(**kw):
    base = dict(
        id="ch9.test.claim",
        statement="s",
        source="§9",
        kind="ordering",
        measure="m",
        ours=Estimate(1.0, 0.5, 1.5, 10),
        scale="smoke",
    )
    return claims.Claim(**{**base, **kw})


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: d["ours"].__setitem__("n", "ten"),
        lambda d: d["ours"].__setitem__("value", 1e308),
        lambda d: d["ours"].__setitem__("high", float("inf")),
        lambda d: d.__setitem__("id", "../../etc/passwd"),
        lambda d: d.__setitem__("kind", "anything"),
        lambda d: d.__setitem__("checks", [{"x": 1}]),
    ],
    ids=["n_text", "value_1e308", "high_inf", "id_path", "kind", "checks"],
)
def test_hostile_claim_records_are_refused_naming_the_file(tmp_path, edit, capsys):
    path = claims.record(_claim(), tmp_path)
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(schema.InvalidFile, match=f"^{path}: not a valid claim record"):
        claims.load_all(tmp_path)
    for fmt in ("table", "csv", "json"):
        assert cli.main(["claims", "--dir", str(tmp_path), "--format", fmt]) == 2
        err = capsys.readouterr().err
        assert str(path) in err and "Traceback" not in err and err.count("\n") == 1


def test_a_deeply_nested_claim_record_is_refused(tmp_path):
    (tmp_path / "deep.json").write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(schema.InvalidFile, match="nested too deeply"):
        claims.load_all(tmp_path)


def test_a_claim_id_must_be_a_safe_file_name(tmp_path):
    with pytest.raises(ValueError, match="claim id"):
        _claim(id="../../etc/passwd")
    with pytest.raises(ValueError, match="claim id"):
        _claim(id="Ch3.Upper")


# ----------------------------------------------------------------------------- seeds, disks, locks
def test_seeds_are_bounded_before_anything_is_planned(capsys):
    for seeds, match in [
        ("18446744073709551616", "2\\*\\*32 - 1"),
        ("4294967296", "2\\*\\*32 - 1"),
        ("0-50000000", "at most 10,000"),
        ("9" * 5000, "2\\*\\*32 - 1"),
    ]:
        with pytest.raises(SystemExit) as exc:
            cli.main(["run", "dyna_maze", "--seeds", seeds, "--dry-run"])
        assert exc.value.code == 2
        assert __import__("re").search(match, capsys.readouterr().err), seeds
    assert cli.parse_seeds("4294967295") == (4294967295,)


def test_a_full_disk_is_found_before_any_run(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9, 0))
    with pytest.raises(OSError, match="not enough disk.*nothing was run"):
        run_sweep([_task(tmp_path)], workers=1, progress=False)
    assert _ran(tmp_path) == 0


def test_a_failing_save_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    import errno

    path = _run_file(tmp_path)
    before = path.read_bytes()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match=f"cannot write {path}.*No space left"):
        _run_file(tmp_path)
    assert path.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def _sweep_in_subprocess(task: Task, *extra: str) -> subprocess.Popen:
    code = (
        "import sys, json; from thesis_rl.repro.sweep import Task, run_sweep;"
        f"t = Task({task.experiment!r}, {task.seed}, json.loads(sys.argv[1]), {str(task.out)!r});"
        "r = run_sweep([t], workers=1, progress=False, wait='--wait' in sys.argv);"
        "print(json.dumps({'finished': r.finished, 'busy': r.busy, 'failed': list(r.failed)}))"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(ROOT / "src")])}
    return subprocess.Popen(
        [sys.executable, "-c", code, json.dumps(dict(task.params)), *extra],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize("wait", [False, True])
def test_two_processes_on_one_run_do_it_once(tmp_path, wait):
    started = tmp_path / "started"
    task = _task(tmp_path, "slow", started=str(started), sleep=4)
    first = _sweep_in_subprocess(task)
    deadline = time.monotonic() + 60
    while not started.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert started.exists(), first.communicate()
    second = _sweep_in_subprocess(task, *(["--wait"] if wait else []))
    out2, err2 = second.communicate(timeout=120)
    out1, _ = first.communicate(timeout=120)
    one, two = json.loads(out1), json.loads(out2)
    assert one["finished"] == [str(task.out)]
    if wait:  # waited for the first, then found the run done
        assert two["busy"] == [] and not two["failed"]
    else:
        assert two["busy"] == [str(task.out)] and "another process is running" in err2
    assert _ran(tmp_path) == 1 and is_done(task)


# ----------------------------------------------------------------------------- the command line
def test_list_piped_into_head_ends_quietly():
    import shlex

    main = "import sys; from thesis_rl.repro.cli import main; sys.exit(main())"
    command = f"{shlex.quote(sys.executable)} -c {shlex.quote(main)} list | head -3"
    proc = subprocess.run(
        ["bash", "-o", "pipefail", "-c", command],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
    )
    assert proc.stdout.count("\n") == 3
    assert proc.stderr == "", proc.stderr
    assert proc.returncode == 0


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("thesis-rl 0.1.0")


def test_claims_reads_the_newest_build_and_says_which(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(claims.ENV_VAR, raising=False)
    monkeypatch.setenv("THESIS_RL_ROOT", str(tmp_path))
    old, new = tmp_path / "build" / "claims", tmp_path / "_build" / "claims" / "abc123"
    monkeypatch.setenv("THESIS_RL_SCALE", "smoke")
    claims.record(_claim(id="ch9.old"), old)
    past = time.time() - 3600
    os.utime(old / "ch9.old.json", (past, past))
    monkeypatch.setenv("THESIS_RL_SCALE", "book")
    claims.record(_claim(id="ch9.new"), new)
    assert cli.main(["claims"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "a book-scale build" in first and str(new) in first


# ----------------------------------------------------------------------------- files and provenance
@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_written_files_follow_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        path = _run_file(tmp_path)
        ckpt = results.save_checkpoint(tmp_path / "c.ckpt", {"step": 1})
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == mode
    assert ckpt.stat().st_mode & 0o777 == mode


def test_run_files_record_a_portable_command(tmp_path, monkeypatch):
    monkeypatch.setenv("THESIS_RL_ROOT", str(tmp_path))
    venv_script = str(tmp_path / ".venv" / "bin" / "thesis-rl")
    argv = [venv_script, "run", "ppo", "--out-dir", str(tmp_path / "data"), "--x=/etc/hosts"]
    assert results.portable_command(argv) == "thesis-rl run ppo --out-dir data --x=/etc/hosts"
    module = str(ROOT / "src" / "thesis_rl" / "repro" / "cli.py")
    assert results.portable_command([module, "list"]) == "python -m thesis_rl.repro.cli list"
    monkeypatch.setattr(sys, "argv", argv)
    assert load_run(_run_file(tmp_path)).meta["command"].startswith("thesis-rl run ppo")


def test_no_stored_run_file_names_a_path_of_another_machine():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "mend_provenance.py"), "--check"],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
    )
    assert proc.returncode == 0, proc.stdout


def test_an_arm_equal_to_its_baseline_by_construction_says_why(tmp_path):
    from thesis_rl.repro import scorecard

    why = "the gate admitted no simulation: this arm is PPO, seed for seed"
    same = _claim(ours=Estimate(0.0, 0.0, 0.0, 10, "t"), identical=why)
    claims.record(same, tmp_path)
    (back,) = claims.load_all(tmp_path)
    assert back.identical == why
    assert why.split(":")[0] in scorecard.claim_line(back, {})
    assert scorecard.table(tmp_path)["equal by construction"].tolist() == [why]
    with pytest.raises(ValueError, match="zero width"):
        _claim(identical=why)  # an interval of noise cannot be equal by construction
