"""numpy conventions: broadcasting, dtypes, views, scalars, threads, memory."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

import lanecast


@pytest.fixture(scope="module")
def table():
    return lanecast.Table.default()


def one_by_one(table, mu, sigma, d, interp="cubic"):
    m, s, dd = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (mu, sigma, d)))
    flat = [table.lookup(a, b, c, interp) for a, b, c in zip(m.ravel().tolist(), s.ravel().tolist(), dd.ravel().tolist())]
    return np.array(flat, dtype=np.float64).reshape(m.shape)


def same_bits(a, b) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_scalars_give_floats_and_arrays_give_arrays(table):
    p = table.lookup(-2, 0.6, 0.3)
    assert type(p) is float
    assert type(table.lookup(np.float32(-2), np.int64(1), 0.3)) is float
    a = table.lookup(np.array(-2.0), 0.6, 0.3)
    assert type(a) is float  # 0-d arrays are scalars, as numpy's ufuncs return them
    v = table.lookup([-2.0], 0.6, 0.3)
    assert isinstance(v, np.ndarray) and v.shape == (1,) and v[0] == p
    e = table.lookup(np.empty((0, 3)), 0.6, 0.3)
    assert e.shape == (0, 3)


@pytest.mark.parametrize(
    "mu,sigma,d",
    [
        (np.linspace(-5, 1, 7)[:, None], 0.8, np.linspace(0.05, 0.95, 5)),  # (7,1) x () x (5,)
        (np.linspace(-5, 1, 6).reshape(2, 3, 1), np.array([0.2, 1.5]).reshape(2, 1, 1), np.linspace(0, 1, 4)),
        ([-1.0, -2.0, -3.0], [0.5, 0.6, 0.7], 0.4),
        (-2.5, np.linspace(0, 2, 9), [[0.1], [0.9]]),
    ],
)
def test_broadcasting_matches_one_point_at_a_time(table, mu, sigma, d):
    got = table.lookup(mu, sigma, d)
    want = one_by_one(table, mu, sigma, d)
    assert got.shape == np.broadcast_shapes(np.shape(mu), np.shape(sigma), np.shape(d))
    assert same_bits(got, want)


def test_dtypes_and_views(table):
    rng = np.random.default_rng(3)
    base = np.stack([rng.uniform(-6, 2, 300), rng.uniform(0, 2, 300), rng.uniform(0, 1, 300)])
    want = one_by_one(table, *base)
    # float32 and float16 inputs are rounded to float32/16 first, as numpy would.
    m32 = base[0].astype(np.float32)
    assert same_bits(table.lookup(m32, base[1], base[2]), one_by_one(table, m32.astype(np.float64), base[1], base[2]))
    # Integers.
    assert same_bits(table.lookup(np.array([-3, -2, 0]), np.array([1, 0, 2]), 0.5),
                     one_by_one(table, [-3.0, -2.0, 0.0], [1.0, 0.0, 2.0], 0.5))
    # Non-contiguous views: every other element, reversed, a transposed column block.
    wide = np.zeros((3, 600))
    wide[:, ::2] = base
    assert same_bits(table.lookup(wide[0, ::2], wide[1, ::2], wide[2, ::2]), want)
    assert same_bits(table.lookup(base[0, ::-1], base[1, ::-1], base[2, ::-1]), want[::-1])
    f = np.asfortranarray(base.reshape(3, 20, 15))
    got = table.lookup(f[0].T, f[1].T, f[2].T)
    assert same_bits(got, want.reshape(20, 15).T)


def test_shapes_that_do_not_broadcast_raise(table):
    with pytest.raises(ValueError, match="do not broadcast"):
        table.lookup(np.zeros(3), np.zeros(4), 0.5)
    with pytest.raises(ValueError, match="do not broadcast"):
        lanecast.prob(np.zeros(3), np.full(2, 30.0), [(33, 1.1, 0.6)])


def test_out_of_table_points_are_clamped_with_a_warning(table):
    with pytest.warns(RuntimeWarning, match=r"\(mu 9.0, sigma 0.5, d 0.5\) lies outside the table; clamped mu"):
        p = table.lookup(9.0, 0.5, 0.5)
    assert p == table.lookup(2.0, 0.5, 0.5)  # the edge of the mu axis
    with pytest.warns(RuntimeWarning, match=r"2 of 3 points lie outside the table .*\(mu sigma\)"):
        table.lookup([9.0, -1.0, -1.0], [0.5, 0.5, 7.0], 0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table.lookup([-1.0, -2.0], 0.5, 0.5)  # inside: no warning


def test_prob_broadcasts_distance_and_ego_speed(table):
    lanes = [(33.0, 1.1, 0.6)]
    x = np.array([100.0, 300.0, 600.0])
    v = np.array([[25.0], [30.0]])
    got = lanecast.prob(x, v, lanes)
    assert got.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            assert got[i, j] == lanecast.prob(x[j], v[i, 0], lanes)
    assert type(lanecast.prob(300, 30, lanes)) is float


def test_thread_count_does_not_change_a_bit(table):
    rng = np.random.default_rng(5)
    n = 200_000  # above the parallel threshold (32768)
    mu, sigma, d = rng.uniform(-6, 2, n), rng.uniform(0, 2, n), rng.uniform(0, 1, n)
    one = table.lookup(mu, sigma, d, threads=1)
    for t in (0, 2, 3, 7):
        assert same_bits(table.lookup(mu, sigma, d, threads=t), one)
    assert same_bits(table.lookup(mu, sigma, d, interp="trilinear", threads=1),
                     table.lookup(mu, sigma, d, interp="trilinear", threads=4))
    # prob over two lanes runs in parallel from 64 points.
    x = rng.uniform(10, 800, 300)
    lanes = [(33.0, 1.1, 0.6), (35.0, 1.0, 0.5)]
    assert same_bits(lanecast.prob(x, 30.0, lanes, threads=1), lanecast.prob(x, 30.0, lanes, threads=3))


def test_ten_million_points_copy_each_input_at_most_once(table):
    n = 10_000_000
    rng = np.random.default_rng(1)
    mu32 = rng.uniform(-6, 2, n).astype(np.float32)  # converted once: 80 MB
    sigma = np.float64(0.7)  # broadcast, never materialised
    d_wide = np.zeros(2 * n)
    d_wide[::2] = rng.uniform(0, 1, n)
    d = d_wide[::2]  # a float64 strided view: read in place, no copy
    out_bytes = 8 * n
    one_copy = 8 * n
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base, _ = tracemalloc.get_traced_memory()
        p = table.lookup(mu32, sigma, d)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    extra = peak - base
    assert p.shape == (n,)
    # The output plus one float64 copy of mu; a second copy of anything
    # (80 MB) would break the bound.
    assert extra <= out_bytes + one_copy + 8 * 2**20, f"peak {extra / 2**20:.0f} MiB"
    assert extra >= out_bytes  # tracemalloc sees numpy's buffers (a bound that cannot fail proves nothing)
    assert p[123_456] == table.lookup(float(mu32[123_456]), 0.7, float(d[123_456]))


def test_the_cell_ordered_batch_path_matches_the_plain_one(table):
    """Batches of 8192+ flat points are visited cell by cell; in-table,
    clamped and bad points come out as one at a time, in the input's order."""
    rng = np.random.default_rng(9)
    n = 100_000
    mu, sigma, d = rng.uniform(-8, 4, n), rng.uniform(0, 2.5, n), rng.uniform(0, 1, n)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        got = table.lookup(mu, sigma, d)
    inside = (mu >= -6) & (mu <= 2) & (sigma <= 2)
    assert f"{(~inside).sum()} of {n} points" in str(w[0].message)
    # A 2-D view of the same points takes the plain path (not flat-indexable).
    with pytest.warns(RuntimeWarning, match=f"{(~inside).sum()} of {n} points"):
        plain = table.lookup(*(x.reshape(400, 250)[:, ::-1] for x in (mu, sigma, d)))
    assert same_bits(got.reshape(400, 250)[:, ::-1], plain)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sample = one_by_one(table, mu[:500], sigma[:500], d[:500])
    assert same_bits(got[:500], sample)
    bad = d.copy()
    bad[[77_777, 88_888]] = [1.5, np.nan]
    with pytest.raises(ValueError, match=r"point 77777 \(.*d = 1.5 is outside"):
        table.lookup(mu, sigma, bad)
