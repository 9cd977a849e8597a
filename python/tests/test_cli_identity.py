"""Bit for bit with the `lanecast` command line: lookup, prob, curve,
fit-traffic and advise on fixed points and cases."""

from __future__ import annotations

import csv
import io
import json
import warnings

import numpy as np
import pytest

import lanecast
from conftest import ROOT


def rows(text: str) -> list[dict]:
    return list(csv.DictReader(io.StringIO(text)))


def random_points(n: int, seed: int) -> np.ndarray:
    """(mu, sigma, d) inside the shipped table, plus 5 % outside mu/sigma."""
    rng = np.random.default_rng(seed)
    mu = rng.uniform(-6.0, 2.0, n)
    sigma = rng.uniform(0.0, 2.0, n)
    d = rng.uniform(0.0, 1.0, n)
    out = rng.random(n) < 0.05
    mu[out] = rng.uniform(-9.0, 5.0, out.sum())
    sigma[out] = rng.uniform(0.0, 3.0, out.sum())
    return np.stack([mu, sigma, d], axis=1)


@pytest.mark.parametrize("interp", ["cubic", "trilinear"])
def test_lookup_is_the_cli_bit_for_bit(cli, tmp_path, interp):
    pts = random_points(400, seed=11)
    f = tmp_path / "points.csv"
    # repr: the shortest string that reads back as the same float.
    f.write_text("mu,sigma,d\n" + "".join(f"{m!r},{s!r},{d!r}\n" for m, s, d in pts.tolist()))
    want = np.array([float(r["p"]) for r in rows(cli("lookup", "tables/default.lct", "--points", str(f), "--interp", interp))])
    t = lanecast.Table.open(ROOT / "tables" / "default.lct")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        got = t.lookup(pts[:, 0], pts[:, 1], pts[:, 2], interp=interp)
        one = [t.lookup(m, s, d, interp=interp) for m, s, d in pts[:8].tolist()]
    assert got.dtype == np.float64 and got.shape == (400,)
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    assert one == want[:8].tolist()
    # The bundled table is the shipped file.
    assert lanecast.Table.default().to_bytes() == t.to_bytes()


CASES = [
    # ego speed, lanes [(speed, mu_t, sigma)], distance
    (30.0, [(33.0, 1.1, 0.6)], 500.0),
    (25.0, [(27.5, 0.4, 0.9)], 180.0),
    (31.3, [(22.0, 1.7, 0.35)], 1200.0),
    (12.0, [(15.0, -0.2, 1.4)], 60.0),
    (30.0, [(33.0, 1.1, 0.6), (35.0, 1.0, 0.5)], 900.0),
    (28.0, [(30.0, 0.8, 0.7), (32.0, 1.3, 0.4), (34.0, 1.5, 0.45)], 1500.0),
]


def lane_flags(lanes):
    out = []
    for v, mu, s in lanes:
        out += ["--lane", f"{v!r},{mu!r},{s!r}"]
    return out


@pytest.mark.parametrize("ego,lanes,distance", CASES)
def test_prob_is_the_cli_bit_for_bit(cli, ego, lanes, distance):
    want = float(cli("prob", "--ego-speed", repr(ego), *lane_flags(lanes), "--distance", repr(distance)))
    assert lanecast.prob(distance, ego, lanes) == want
    # Other gap rules and lane-change times, and an array of distances.
    extra = ["--delta", "1.2", "--s0", "2.5", "--gap-extra", "4.5", "--lane-change-time", "2.5"]
    want2 = float(cli("prob", "--ego-speed", repr(ego), *lane_flags(lanes), "--distance", repr(distance), *extra))
    got = lanecast.prob([distance, distance / 2], ego, lanes, delta=1.2, s0=2.5, gap_extra=4.5, lane_change_time=2.5)
    assert got[0] == want2
    assert got[1] == lanecast.prob(distance / 2, ego, lanes, delta=1.2, s0=2.5, gap_extra=4.5, lane_change_time=2.5)


def test_curve_is_the_cli_bit_for_bit(cli):
    lanes = [(33.0, 1.1, 0.6), (35.0, 1.0, 0.5)]
    text = cli("curve", "--ego-speed", "30", *lane_flags(lanes), "--max-distance", "400", "--step", "2.5")
    table = rows(text)
    d, p = lanecast.curve(30.0, lanes, 400.0, 2.5)
    assert p.shape == (2, len(table)) and d.shape == (len(table),)
    assert d.tolist() == [float(r["distance"]) for r in table]
    assert p[0].tolist() == [float(r["p_2_lanes"]) for r in table]
    assert p[1].tolist() == [float(r["p_3_lanes"]) for r in table]


def test_fit_traffic_and_advise_are_the_cli_bit_for_bit(cli, tmp_path, records_file, i81_road):
    params = tmp_path / "params.csv"
    cli("fit-traffic", str(records_file), "-o", str(params))
    cli_rows = rows(params.read_text())
    fitted = lanecast.fit_traffic(records_file, as_frame=False)
    assert len(fitted) == len(cli_rows) > 0
    for mine, theirs in zip(fitted, cli_rows):
        assert mine["link"] == theirs["link"] and mine["lane"] == int(theirs["lane"])
        for k in ("speed_mps", "mu_t", "sigma"):
            assert mine[k] == (float(theirs[k]) if theirs[k] else None)
        assert mine["count"] == int(theirs["count"]) and mine["flag"] == theirs["flag"]
    # From columns (a dict of lists here; a DataFrame works the same way).
    recs = rows(records_file.read_text())
    cols = {c: [r[c] for r in recs] for c in ("detector", "lane", "time_s", "speed_mps")}
    cols["lane"] = [int(x) for x in cols["lane"]]
    cols["time_s"] = [float(x) for x in cols["time_s"]]
    cols["speed_mps"] = [float(x) for x in cols["speed_mps"]]
    assert lanecast.fit_traffic(cols, as_frame=False) == fitted

    # One advisor from the CLI's file, one from fit_traffic's rows.
    from_file = lanecast.Advisor(i81_road, params)
    from_rows = lanecast.Advisor(json.loads(i81_road.read_text()), fitted)
    cases = [
        # lane, position, speed, time, lead, lag, seed
        (3, 1812.0, 31.0, 100.0, None, None, 1),
        (3, 1000.0, 31.0, 100.0, None, None, 1),
        (3, 1880.0, 29.0, 400.0, (12.0, 30.0), (8.0, 33.0), 5),
        (3, 1890.0, 29.0, 400.0, (40.0, 30.0), None, 2),
        (2, 2900.0, 27.0, 700.0, None, (30.0, 26.0), 9),
        (2, 3150.0, 27.0, 700.0, (25.0, 27.0), (25.0, 27.0), 3),
        (1, 2000.0, 27.0, 300.0, None, None, 1),
        (3, 600.0, 33.0, 1700.0, None, None, 1),
    ]
    batch_in = []
    for lane, pos, v, t, lead, lag, seed in cases:
        args = ["advise", "--road", str(i81_road), "--params", str(params), "--lane", str(lane),
                "--position", repr(pos), "--speed", repr(v), "--time", repr(t), "--seed", str(seed), "--json"]
        if lead:
            args += ["--lead", f"{lead[0]!r},{lead[1]!r}"]
        if lag:
            args += ["--lag", f"{lag[0]!r},{lag[1]!r}"]
        want = json.loads(cli(*args))
        for adv in (from_file, from_rows):
            a = adv.advise(lane, pos, v, t, lead=lead, lag=lag, seed=seed)
            assert a.decision == want["decision"]
            assert a.reason == want["reason"]
            assert a.explanation == want["explanation"]
            assert a.probability == want["probability"]
            assert a.distance_to_lane_end == want["distance_to_lane_end"]
            assert a.lane_changes == want["lane_changes"]
            assert a.speed_guard_applied == want["speed_guard_applied"]
        nan = float("nan")
        batch_in.append((lane, pos, v, t, *(lead or (nan, nan)), *(lag or (nan, nan)), seed))
    cols = list(zip(*batch_in))
    b = from_file.advise_many(np.array(cols[0]), *[np.array(c) for c in cols[1:8]], seed=np.array(cols[8]))
    for k, case in enumerate(cases):
        one = from_file.advise(*case[:4], lead=case[4], lag=case[5], seed=case[6])
        assert b.decision[k] == one.decision and b.reason[k] == one.reason
        assert (np.isnan(b.probability[k]) if one.probability is None else b.probability[k] == one.probability)
        assert b.lane_changes[k] == one.lane_changes
        assert b.speed_guard_applied[k] == one.speed_guard_applied


def test_pandas_frames_in_and_out(records_file, i81_road):
    pd = pytest.importorskip("pandas")
    frame = lanecast.fit_traffic(records_file)
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.columns) == ["link", "lane", "start_s", "end_s", "speed_mps", "mu_t", "sigma", "count", "flag"]
    rows = lanecast.fit_traffic(records_file, as_frame=False)
    assert frame["mu_t"].tolist() == [r["mu_t"] for r in rows]
    # Records as a DataFrame, parameters as a DataFrame.
    recs = pd.read_csv(records_file, dtype={"detector": str})
    assert lanecast.fit_traffic(recs).equals(frame)
    a = lanecast.Advisor(i81_road, frame).advise(3, 1812.0, 31.0, 100.0)
    b = lanecast.Advisor(i81_road, rows).advise(3, 1812.0, 31.0, 100.0)
    assert a == b and a.probability is not None
