"""Atomic finalisation: a crash leaves a complete file or none under the final name."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from lookahead_cli.data import TransitionDataset, TransitionWriter, merge_datasets
from lookahead_cli.data.synthetic import TINY_LINEAR_LAYOUT as LAYOUT

S, A = LAYOUT.size, 3


def _add(writer: TransitionWriter, n_envs: int, t: int) -> None:
    rng = np.random.default_rng(t)
    done = np.zeros(n_envs, bool)
    done[t % n_envs] = t % 5 == 4
    writer.add(rng.normal(size=(n_envs, S)), rng.uniform(-1, 1, (n_envs, A)),
               rng.normal(size=(n_envs, S)), None, rng.normal(size=n_envs), done,
               np.zeros(n_envs, bool))


def test_exception_keeps_a_partial_shard_and_no_final_file(tmp_path):
    final = tmp_path / "data.h5"
    with pytest.raises(RuntimeError, match="simulated crash"):
        with TransitionWriter(final, layout=LAYOUT, action_size=A, goal_size=0,
                              num_envs=2) as w:
            for t in range(20):
                _add(w, 2, t)
            raise RuntimeError("simulated crash")
    assert not final.exists()
    partial = tmp_path / "data.partial-1.h5"
    assert w.partial_path == partial and partial.exists()
    with TransitionDataset(partial) as ds:
        assert not ds.complete and ds.num_transitions == 40
    assert [p.name for p in tmp_path.iterdir()] == ["data.partial-1.h5"]  # no temp left
    # a second crash takes the next free partial name; both merge into a complete file
    with pytest.raises(KeyboardInterrupt):
        with TransitionWriter(final, layout=LAYOUT, action_size=A, goal_size=0,
                              num_envs=2) as w2:
            _add(w2, 2, 0)
            raise KeyboardInterrupt
    assert w2.partial_path == tmp_path / "data.partial-2.h5"
    merged = merge_datasets([partial, w2.partial_path], final)
    with TransitionDataset(merged) as ds:
        assert ds.complete and ds.num_transitions == 42 and ds.attrs["partial_inputs"] == 2


def test_abort_without_data_keeps_nothing(tmp_path):
    w = TransitionWriter(tmp_path / "x.h5", layout=LAYOUT, action_size=A, goal_size=0,
                         num_envs=1)
    assert w.abort() is None
    assert list(tmp_path.iterdir()) == []


WRITER_SCRIPT = textwrap.dedent("""
    import sys, numpy as np
    from lookahead_cli.data import TransitionWriter
    from lookahead_cli.data.synthetic import TINY_LINEAR_LAYOUT as L
    w = TransitionWriter(sys.argv[1], layout=L, action_size=3, goal_size=0, num_envs=4,
                         flush_rows=64)
    no = np.zeros(4, bool)
    t = 0
    while True:
        w.add(np.ones((4, L.size)) * t, np.zeros((4, 3)), np.ones((4, L.size)), None,
              np.zeros(4), no | (t % 7 == 6), no)
        t += 1
        if t == 300:
            print("ready", flush=True)
""")


def test_hard_kill_mid_write_leaves_no_final_file(tmp_path):
    final = tmp_path / "killed.h5"
    proc = subprocess.Popen([sys.executable, "-c", WRITER_SCRIPT, str(final)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.2)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert not final.exists()
    leftovers = [p.name for p in tmp_path.iterdir()]
    assert len(leftovers) == 1 and leftovers[0].startswith(".killed.h5.writing-")
