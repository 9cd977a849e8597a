"""lanecast.generate: the CLI's table, on every backend and thread count;
Ctrl-C stops it promptly and leaves nothing behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import _thread

import numpy as np
import pytest

import lanecast
from conftest import IN_CI, need

SMALL = "mu=-3:1:0.5;sigma=0:1.5:0.25;d=0:1:0.05"


def payload(t: lanecast.Table) -> np.ndarray:
    return t.to_numpy()


def test_the_table_is_the_clis(cli, tmp_path):
    out = tmp_path / "small.lct"
    cli("generate", "--grid", SMALL, "--samples", "3000", "--seed", "99", "--backend", "cpu", "-q", "-o", str(out))
    theirs = lanecast.Table.open(out)
    mine = lanecast.generate(grid=SMALL, samples=3000, seed=99, backend="cpu", progress=False)
    assert np.array_equal(payload(mine), payload(theirs))
    assert (mine.samples, mine.seed, mine.encoding) == (3000, 99, "unorm16")
    # Header and payload are the same bytes; only the provenance differs.
    prov = mine.provenance
    assert prov["backend"] == "cpu" and prov["samples_per_cell"] == 3000 and prov["seed"] == 99
    assert prov["command_line"][0] == "python: lanecast.generate"
    saved = tmp_path / "mine.lct"
    mine.save(saved)
    assert lanecast.Table.open(saved).to_bytes() == mine.to_bytes()


def test_threads_and_encodings():
    a = lanecast.generate(grid=SMALL, samples=2000, seed=5, backend="cpu", threads=1, progress=False)
    b = lanecast.generate(grid=SMALL, samples=2000, seed=5, backend="cpu", threads=3, progress=False)
    assert np.array_equal(payload(a), payload(b))
    c = lanecast.generate(grid=SMALL, samples=2000, seed=5, backend="cpu", encoding="counts", progress=False)
    assert c.encoding == "counts"
    assert np.array_equal(np.round(payload(c) * 65535), np.round(payload(a) * 65535))


def test_the_gpu_gives_the_cpus_table():
    try:
        g = lanecast.generate(grid=SMALL, samples=2000, seed=5, backend="gpu", progress=False)
    except ValueError as e:
        need(not os.environ.get("LANECAST_REQUIRE_GPU"), f"no GPU adapter opened ({e})")
        pytest.skip(f"no GPU adapter: {e}")
    c = lanecast.generate(grid=SMALL, samples=2000, seed=5, backend="cpu", progress=False)
    assert g.provenance["backend"] == "gpu"
    assert np.array_equal(payload(g), payload(c))


def test_a_progress_bar_shows_with_tqdm(capsys):
    pytest.importorskip("tqdm")
    lanecast.generate(grid=SMALL, samples=2000, backend="cpu", progress=True)
    err = capsys.readouterr().err
    assert "lanecast.generate" in err and "2000/2000" in err


def test_keyboard_interrupt_is_prompt():
    # A job of minutes; SIGINT (as Ctrl-C) after 0.5 s.
    threading.Timer(0.5, _thread.interrupt_main).start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        lanecast.generate(grid="reference", samples=10**8, backend="cpu", progress=False)
    assert time.monotonic() - t0 < 3.0


def test_ctrl_c_in_a_script_leaves_no_file(tmp_path):
    script = textwrap.dedent(
        """
        import lanecast, sys
        print("started", flush=True)
        t = lanecast.generate(grid="reference", samples=10**8, backend="cpu", progress=False)
        t.save("table.lct")
        """
    )
    p = subprocess.Popen([sys.executable, "-c", script], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "started"
    time.sleep(1.0)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert time.monotonic() - t0 < 5.0
    assert p.returncode != 0 and "KeyboardInterrupt" in err
    assert list(tmp_path.iterdir()) == []
