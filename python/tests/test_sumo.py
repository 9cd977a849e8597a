"""The TraCI controller: the road read from and checked against SUMO
networks, and examples/sumo_advisor.py on a generic lane drop and on the
case study's I-81 network."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys

import pytest

import lanecast
from conftest import ROOT, need

EXAMPLE = ROOT / "python" / "examples" / "sumo_advisor.py"
GENERIC = ROOT / "python" / "examples" / "lane_drop"


@pytest.fixture(scope="module")
def sumo():
    need(importlib.util.find_spec("sumo") is not None, "SUMO is not installed (pip install eclipse-sumo)")
    from lanecast import sumo as ls

    return ls


@pytest.fixture(scope="module")
def i81_net(sumo, case_study_bin, tmp_path_factory):
    out = tmp_path_factory.mktemp("i81")
    r = subprocess.run([str(case_study_bin), "network", "--road", str(ROOT / "examples" / "i81.json"),
                        "--out", str(out), "--name", "i81"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return out / "i81.net.xml"


def test_the_generic_road_is_read_from_its_network(sumo):
    route = sumo.route_from_net(GENERIC / "lane_drop.net.xml")
    assert route.edges == ["approach", "merge"]
    links = route.road["links"]
    assert [(l["id"], l["lanes"]) for l in links] == [("approach", 3), ("merge", 2)]
    assert abs(links[0]["length"] - 1596.0) < 1e-9
    assert route.road["drops"] == [{"after_link": "approach", "sign_distance": 1000.0}]
    adv = lanecast.Advisor(route.road, [])
    assert adv.road["drops"][0]["position"] == pytest.approx(1596.0)
    # The left lane ends; without parameters the advisor says so.
    a = adv.advise(2, 1500.0, 25.0, 10.0)
    assert (a.reason, a.lane_changes, a.distance_to_lane_end) == ("parameters_missing", 1, pytest.approx(96.0))
    assert adv.advise(1, 1500.0, 25.0, 10.0).reason == "not_on_ending_lane"
    assert route.position("merge", 10.0) == pytest.approx(1606.0)
    assert route.position(":drop_0", 1.0) is None


def test_a_road_file_is_checked_against_the_network(sumo, i81_net):
    road = ROOT / "examples" / "i81.json"
    route = sumo.route_from_net(i81_net, road=road)
    assert route.edges == ["link1", "link2", "link3", "link4", "link5"]
    assert all(abs(s - 1.0) < 0.02 for s in route.scale)
    import json

    bad = json.loads(road.read_text())
    bad["links"][2]["lanes"] = 4
    bad["drops"] = [{"after_link": "4", "sign_distance": 1740}]
    with pytest.raises(ValueError, match="link 3 has 4 lanes but edge link3 has 3"):
        sumo.route_from_net(i81_net, road=bad)
    longer = json.loads(road.read_text())
    longer["links"][0]["length"] = 4000
    with pytest.raises(ValueError, match="more than 2 % apart"):
        sumo.route_from_net(i81_net, road=longer)


def test_a_network_that_drops_another_lane_is_refused(sumo, tmp_path):
    # netconvert left to itself ends the rightmost lane.
    net = tmp_path / "right.net.xml"
    r = subprocess.run([sumo.sumo_binary("netconvert"), "--node-files", str(GENERIC / "lane_drop.nod.xml"),
                        "--edge-files", str(GENERIC / "lane_drop.edg.xml"), "--no-turnarounds", "true",
                        "--output-file", str(net)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with pytest.raises(ValueError, match="leftmost lanes end"):
        sumo.route_from_net(net)


def run_example(*args: str) -> str:
    r = subprocess.run([sys.executable, str(EXAMPLE), "--end", "300", "--warmup", "60", *args],
                       capture_output=True, text=True, cwd=EXAMPLE.parent, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = re.findall(r"^\s*1\s+(\d+\.\d+)\s+(\d+\.\d+)\s+([+-]\d+\.\d+)\s+\((\d+) and (\d+) trips; (\d+) lane changes advised\)",
                      r.stdout, re.M)
    assert len(rows) == 1, r.stdout
    base, adv, diff, n, m, commands = rows[0]
    assert float(diff) == pytest.approx(float(adv) - float(base), abs=0.011)
    assert int(n) > 50 and int(m) > 50 and int(commands) > 0, r.stdout
    return r.stdout


def test_the_example_runs_on_a_generic_lane_drop(sumo):
    out = run_example("--net", "lane_drop/lane_drop.net.xml")
    assert "2 links, 1 lane drops" in out


def test_the_example_runs_on_the_case_studys_i81_network(sumo, i81_net):
    out = run_example("--net", str(i81_net), "--road", str(ROOT / "examples" / "i81.json"))
    assert "I-81" in out and "5 links, 2 lane drops" in out
