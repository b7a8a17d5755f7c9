"""Run directories: atomic writes, manifest, metrics."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from lookahead_cli import runs
from lookahead_cli.errors import UserError


def test_atomic_write_replaces_only_on_success(tmp_path):
    target = tmp_path / "out.json"
    runs.atomic_write_json(target, {"a": 1})
    with pytest.raises(RuntimeError):
        with runs.atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash")
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_hard_kill_never_leaves_half_file_under_final_name(tmp_path):
    target = tmp_path / "big.bin"
    code = (
        "import os, sys\n"
        "from lookahead_cli.runs import atomic_path\n"
        f"with atomic_path({str(target)!r}) as tmp:\n"
        "    open(tmp, 'wb').write(b'x' * 1000)\n"
        "    os._exit(9)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code])
    assert proc.returncode == 9
    assert not target.exists()


def test_manifest_and_metrics(tmp_path):
    src = tmp_path / "input.bin"
    src.write_bytes(b"abc")
    run = runs.RunDir(tmp_path / "run", "demo")
    run.seed = 7
    digest = run.add_input("--dataset", src)
    assert digest == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    run.log_metrics({"step": 1, "reward": 0.5})
    run.log_metrics({"step": 2, "reward": 0.7})
    with open(run.file("metrics.jsonl"), "a") as fh:
        fh.write('{"step": 3, "rew')  # a line cut by a hard kill
    run.write_manifest("finished")
    man = json.loads(run.file("manifest.json").read_text())
    assert man["seed"] == 7 and man["status"] == "finished" and man["command"] == "demo"
    assert man["inputs"][f"--dataset:{src}"] == digest
    assert man["torch"] and man["python"] and isinstance(man["argv"], list)
    assert [r["step"] for r in run.read_metrics()] == [1, 2]


def test_missing_input_and_run_dir(tmp_path):
    run = runs.RunDir(tmp_path / "r", "demo")
    with pytest.raises(UserError, match="--dataset: not found"):
        run.add_input("--dataset", tmp_path / "nope.h5")
    with pytest.raises(UserError, match="run directory not found"):
        runs.require_run_dir(tmp_path / "nowhere", "--policy-run")
    with pytest.raises(UserError, match="not a finished run"):
        runs.require_run_dir(tmp_path / "r", "--policy-run", must_have="policy")


def test_directory_hash_is_stable(tmp_path):
    d = tmp_path / "d"
    (d / "sub").mkdir(parents=True)
    (d / "a.txt").write_text("1")
    (d / "sub" / "b.txt").write_text("2")
    h1 = runs.sha256_of(d)
    os.utime(d / "a.txt", (0, 0))
    assert runs.sha256_of(d) == h1
    (d / "a.txt").write_text("3")
    assert runs.sha256_of(d) != h1


def test_default_run_dir_is_unique(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    a = runs.default_run_dir("x", "cube")
    a.mkdir(parents=True)
    b = runs.default_run_dir("x", "cube")
    assert a != b and a.parts[:2] == ("runs", "x")
