"""Bad input raises a Python exception with the CLI's message; nothing
crashes the interpreter."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import lanecast
from conftest import ROOT

LANES = [(33.0, 1.1, 0.6)]


@pytest.fixture(scope="module")
def table():
    return lanecast.Table.default()


@pytest.mark.parametrize(
    "args,match",
    [
        ((float("nan"), 0.5, 0.5), "point 0 .*mu = NaN is not a finite number"),
        ((-1.0, -0.1, 0.5), "sigma = -0.1 is negative"),
        ((-1.0, 0.5, 1.5), r"d = 1.5 is outside \[0, 1\]"),
        (([-1.0, -1.0, np.inf], 0.5, 0.5), "point 2 .*mu = inf is not a finite number"),
        (("abc", 0.5, 0.5), "mu must be numbers"),
    ],
)
def test_bad_points_raise_value_error(table, args, match):
    with pytest.raises(ValueError, match=match):
        table.lookup(*args)


def test_bad_scheme_and_threads(table):
    with pytest.raises(ValueError, match='interp "quintic" is not a scheme'):
        table.lookup(-1, 0.5, 0.5, interp="quintic")
    with pytest.raises(ValueError, match="threads -1 must be at least 0"):
        table.lookup(-1, 0.5, 0.5, threads=-1)
    with pytest.raises(ValueError, match="worker threads asked for"):
        table.lookup(np.zeros(40000), 0.5, 0.5, threads=100_000)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(distance=500, ego_speed=-3, lanes=LANES), "point 0 .*speed"),
        (dict(distance=float("nan"), ego_speed=30, lanes=LANES), "distance"),
        (dict(distance=500, ego_speed=30, lanes=[]), "lanes is empty"),
        (dict(distance=500, ego_speed=30, lanes=[(33.0, 1.1)]), r"lanes\[0\] .* must be \(speed, mu_t, sigma\)"),
        (dict(distance=500, ego_speed=30, lanes=[(33.0, 1.1, -0.6)]), "sigma"),
        (dict(distance=1e12, ego_speed=30, lanes=LANES * 2), "shorter distance"),
    ],
)
def test_bad_situations_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lanecast.prob(**kwargs)


def test_bad_curves_raise_value_error():
    with pytest.raises(ValueError, match="step"):
        lanecast.curve(30, LANES, 100, step=0)
    with pytest.raises(ValueError, match="larger step or a shorter max_distance"):
        lanecast.curve(30, LANES, 1e12, step=0.001)


def test_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="cannot read table .*nope.lct"):
        lanecast.Table.open(tmp_path / "nope.lct")
    with pytest.raises(IsADirectoryError):
        lanecast.fit_traffic(tmp_path)
    with pytest.raises(FileNotFoundError, match="records"):
        lanecast.fit_traffic(tmp_path / "records.csv")
    if os.geteuid() != 0:  # root reads anything
        locked = tmp_path / "locked.lct"
        locked.write_bytes(lanecast.Table.default().to_bytes()[:100])
        locked.chmod(0)
        with pytest.raises(PermissionError):
            lanecast.Table.open(locked)


def test_damaged_and_foreign_tables_raise_table_error(tmp_path):
    good = lanecast.Table.default().to_bytes()
    cases = {
        "truncated.lct": good[: len(good) // 2],
        "header-only.lct": good[:40],
        "empty.lct": b"",
        "flipped.lct": good[:-1000] + bytes([good[-1000] ^ 0x40]) + good[-999:],
        "foreign.png": b"\x89PNG\r\n\x1a\n" + b"\0" * 200,
    }
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(lanecast.TableError, match="is not a valid table") as e:
            lanecast.Table.open(p)
        assert isinstance(e.value, ValueError)
        with pytest.raises(lanecast.TableError):
            lanecast.Table.from_bytes(data)


def test_a_partial_table_is_refused(cli, tmp_path):
    shard = tmp_path / "shard.lct"
    cli("generate", "--grid", "mu=-1:0:0.5;sigma=0.5;d=0:1:0.5", "--samples", "2000", "--paths", "0..1000",
        "-o", str(shard), "-q", "--backend", "cpu")
    with pytest.raises(lanecast.TableError, match="partial table .*merge the shards first"):
        lanecast.Table.open(shard)


def test_damaged_tables_never_crash_the_interpreter(tmp_path):
    """Every single-byte corruption of a small table's header raises or
    loads; the interpreter survives all of them (checked in a child)."""
    code = r"""
import sys, lanecast
good = lanecast.generate(grid="mu=-1:0:0.5;sigma=0.5;d=0:1:0.5", samples=500, backend="cpu", progress=False).to_bytes()
bad = 0
for i in range(min(len(good), 400)):
    for flip in (0x01, 0x80, 0xFF):
        data = bytearray(good); data[i] ^= flip
        try:
            t = lanecast.Table.from_bytes(bytes(data))
            t.lookup(-0.5, 0.5, 0.5)
        except (lanecast.TableError, ValueError):
            bad += 1
for n in range(0, len(good), 7):
    try:
        lanecast.Table.from_bytes(good[:n])
    except lanecast.TableError:
        bad += 1
print(bad)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout) > 300


def test_advisor_inputs(i81_road, records_file):
    params = lanecast.fit_traffic(records_file, as_frame=False)
    with pytest.raises(ValueError, match=r"threshold 1.5 must lie in \[0, 1\]"):
        lanecast.Advisor(i81_road, params, threshold=1.5)
    with pytest.raises(ValueError, match="speed_guard -1"):
        lanecast.Advisor(i81_road, params, speed_guard=-1)
    with pytest.raises(ValueError, match="road: .*no lane drop"):
        lanecast.Advisor({"links": [{"id": "a", "length": 100, "lanes": 2}], "drops": []}, params)
    with pytest.raises(FileNotFoundError):
        lanecast.Advisor(i81_road.with_name("missing.json"), params)
    with pytest.raises(ValueError, match="params has no column 'lane'"):
        lanecast.Advisor(i81_road, {"link": ["1"]})
    adv = lanecast.Advisor(i81_road, params)
    with pytest.raises(ValueError, match="speed"):
        adv.advise(3, 1000.0, -5.0, 100.0)
    with pytest.raises(ValueError, match="off the road|outside|beyond|road"):
        adv.advise(3, 1e7, 30.0, 100.0)
    with pytest.raises(ValueError, match="lane 7"):
        adv.advise(7, 1000.0, 30.0, 100.0)
    with pytest.raises(ValueError, match="lane -1 must be at least 0"):
        adv.advise(-1, 1000.0, 30.0, 100.0)
    with pytest.raises(ValueError, match="lead .* finite"):
        adv.advise(3, 1000.0, 30.0, 100.0, lead=(float("inf"), 3.0))
    with pytest.raises(ValueError, match="vehicle 1: "):
        adv.advise_many([3, 3], [1000.0, 1000.0], [30.0, -1.0], 100.0)
    with pytest.raises(ValueError, match="lane must hold non-negative integers"):
        adv.advise_many([3.5], [1000.0], [30.0], 100.0)


def test_fit_traffic_inputs(tmp_path):
    with pytest.raises(ValueError, match="records has no column 'time_s'"):
        lanecast.fit_traffic({"detector": ["a"], "lane": [0], "speed_mps": [3.0]})
    bad = tmp_path / "bad.csv"
    bad.write_text("detector,lane,time_s,speed_mps\na,0,1.0,-3\n")
    with pytest.raises(ValueError, match="line 2.*speed -3"):
        lanecast.fit_traffic(bad)
    with pytest.raises(ValueError, match="interval"):
        lanecast.fit_traffic({"detector": ["a"], "lane": [0], "time_s": [1.0], "speed_mps": [3.0]}, interval=0)


def test_generate_inputs():
    with pytest.raises(ValueError, match="unknown grid `nonsense`"):
        lanecast.generate(grid="nonsense", samples=10, progress=False)
    with pytest.raises(ValueError, match="grid: "):
        lanecast.generate(grid="mu=0:-1:0.5;sigma=0.5;d=0:1:0.5", samples=10, progress=False)
    with pytest.raises(ValueError, match="samples 0 must be at least 1"):
        lanecast.generate(samples=0, progress=False)
    with pytest.raises(ValueError, match="samples -5 must be at least 1"):
        lanecast.generate(samples=-5, progress=False)
    with pytest.raises(ValueError, match='backend "tpu"'):
        lanecast.generate(grid="mu=0;sigma=0.5;d=0.5", samples=10, backend="tpu", progress=False)
    with pytest.raises(ValueError, match="unknown encoding"):
        lanecast.generate(grid="mu=0;sigma=0.5;d=0.5", samples=10, encoding="f8", progress=False)
    with pytest.raises(ValueError, match="adapter chooses a GPU adapter"):
        lanecast.generate(grid="mu=0;sigma=0.5;d=0.5", samples=10, backend="cpu", adapter="x", progress=False)


def test_a_device_that_never_ends_is_refused():
    # /dev/zero has no length to check first; the reader stops after 2 GiB.
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero here")
    with pytest.raises(ValueError, match="holds more than 2 GiB of text"):
        lanecast.fit_traffic("/dev/zero")
