"""Table: the bundled table, axes, nodes, metadata, from any folder."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

import lanecast
from conftest import ROOT


def test_axes_and_nodes():
    t = lanecast.Table.default()
    ax = t.axes
    assert set(ax) == {"mu", "sigma", "d"}
    assert ax["mu"][0] == -6.0 and ax["mu"][-1] == 2.0 and ax["d"][-1] == 1.0
    a = t.to_numpy()
    assert a.dtype == np.float64 and a.shape == (len(ax["mu"]), len(ax["sigma"]), len(ax["d"])) == t.shape
    assert a.flags.c_contiguous and 0.0 <= a.min() and a.max() <= 1.0
    # At a node, trilinear interpolation is the node.
    for i, j, k in [(0, 0, 0), (100, 20, 50), (320, 80, 200), (7, 33, 101)]:
        p = t.lookup(ax["mu"][i], ax["sigma"][j], ax["d"][k], interp="trilinear")
        assert p == a[i, j, k]
    # P falls with d (a gap of at least d).
    assert (np.diff(a, axis=2) <= 1e-12).all()


def test_metadata():
    t = lanecast.Table.default()
    assert t.samples == 4_000_000 and t.encoding == "unorm16" and t.path is None
    prov = t.provenance
    assert prov["samples_per_cell"] == 4_000_000 and "crate_version" in prov
    opened = lanecast.Table.open(ROOT / "tables" / "default.lct")
    assert opened.path.endswith("default.lct")
    assert "321x81x201" in repr(opened)


def test_the_bundled_table_works_from_any_folder(tmp_path):
    code = (
        "import lanecast, os; assert not os.path.exists('tables');"
        "print(lanecast.prob(500.0, 30.0, [(33.0, 1.1, 0.6)]), lanecast.Table.default().lookup(-2, 0.6, 0.3))"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    p, q = map(float, r.stdout.split())
    assert p == lanecast.prob(500.0, 30.0, [(33.0, 1.1, 0.6)])
    assert q == lanecast.Table.default().lookup(-2, 0.6, 0.3)
