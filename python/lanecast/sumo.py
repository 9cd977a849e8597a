"""lanecast in SUMO: the road read from a network, detector records from
TraCI, and the lane-drop advisory driving smart cars.

Works with ``traci`` (a SUMO process over a socket) and ``libsumo`` (SUMO in
this process) alike: pass the module you use. Both ship with the
``eclipse-sumo`` wheel under ``$SUMO_HOME/tools``; :func:`import_traci` finds
them. Nothing here is specific to one road: the road is read from (or
checked against) the ``.net.xml``.

Road positions are metres from the start of the route's first edge, along
its edges' lanes, as :class:`lanecast.Advisor` takes them; lanes are
numbered from the right (0 = rightmost), as in SUMO.
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import lanecast

__all__ = [
    "AdvisoryController",
    "DetectorRecorder",
    "Route",
    "import_traci",
    "route_from_net",
    "sumo_binary",
    "time_loss",
    "write_detectors",
]


def import_traci(use_libsumo: bool = False):
    """The ``traci`` (or ``libsumo``) module, adding ``$SUMO_HOME/tools`` to
    ``sys.path`` when it is not importable yet (the eclipse-sumo wheel's
    ``sumo`` package tells where SUMO_HOME is)."""
    name = "libsumo" if use_libsumo else "traci"
    try:
        return __import__(name)
    except ImportError:
        pass
    home = os.environ.get("SUMO_HOME")
    if not home:
        try:
            import sumo  # the eclipse-sumo wheel

            home = sumo.SUMO_HOME
        except ImportError:
            raise ImportError(
                f"cannot import {name}: install SUMO (`pip install eclipse-sumo`) or set SUMO_HOME"
            ) from None
    sys.path.append(os.path.join(home, "tools"))
    return __import__(name)


def sumo_binary(name: str = "sumo") -> str:
    """The path of a SUMO program (``sumo``, ``netconvert``): $SUMO_HOME/bin,
    else the eclipse-sumo wheel's, else the name for PATH to resolve."""
    home = os.environ.get("SUMO_HOME")
    if not home:
        try:
            import sumo

            home = sumo.SUMO_HOME
        except ImportError:
            return name
    exe = os.path.join(home, "bin", name)
    return exe if os.path.exists(exe) else name


@dataclass
class Route:
    """A carriageway of consecutive edges and the lanecast road on it.

    ``road`` is the road dict :class:`lanecast.Advisor` reads; ``edges`` the
    SUMO edge ids of its links, in order; ``scale[i]`` converts a lane
    position on edge i into metres of link i (1 when the road was read from
    the network, close to 1 when a road file was checked against it)."""

    road: Dict[str, Any]
    edges: List[str]
    scale: List[float]
    starts: List[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        start, self.starts = 0.0, []
        for link in self.road["links"]:
            self.starts.append(start)
            start += float(link["length"]) * (0.3048 if self.road.get("length_unit") == "ft" else 1.0)
        self._index = {e: i for i, e in enumerate(self.edges)}

    def position(self, edge: str, lane_position: float) -> Optional[float]:
        """Road position (m) of ``lane_position`` on ``edge``; None off the
        route (junction internals, other roads)."""
        i = self._index.get(edge)
        if i is None:
            return None
        return self.starts[i] + lane_position * self.scale[i]


def _chain(net: ET.Element) -> List[str]:
    """The edges of a network that form one chain from its only source."""
    edges = {e.get("id"): e for e in net.iter("edge") if e.get("function") != "internal"}
    succ: Dict[str, set] = {e: set() for e in edges}
    has_pred = set()
    for c in net.iter("connection"):
        a, b = c.get("from"), c.get("to")
        if a in edges and b in edges:
            succ[a].add(b)
            has_pred.add(b)
    sources = [e for e in edges if e not in has_pred]
    if len(sources) != 1:
        raise ValueError(
            f"the network has {len(sources)} edges without a predecessor ({', '.join(sorted(sources)[:5])}); "
            "name the carriageway's edges in order (edges=[...], --edges)"
        )
    chain = [sources[0]]
    while succ[chain[-1]]:
        nxt = succ[chain[-1]]
        if len(nxt) != 1:
            raise ValueError(f"edge {chain[-1]} leads to {len(nxt)} edges; name the carriageway's edges (--edges)")
        (e,) = nxt
        if e in chain:
            raise ValueError(f"the edges loop back to {e}; name the carriageway's edges (--edges)")
        chain.append(e)
    return chain


def route_from_net(
    net_file: os.PathLike | str,
    edges: Optional[Sequence[str]] = None,
    road: Optional[os.PathLike | str | Dict[str, Any]] = None,
    sign_distance: float = 1000.0,
) -> Route:
    """The road of a SUMO network, read from it or checked against it.

    ``edges`` are the carriageway's edge ids in driving order (default: the
    network's one chain of edges). Without ``road`` each edge becomes a link
    (its length and lane count) and each fall in the lane count a lane drop
    with its first sign ``sign_distance`` metres before the lane end. With
    ``road`` (a road file or dict, e.g. examples/i81.json) its links are
    checked against the edges: the same lane counts and lengths within 2 %.

    lanecast's road model has the leftmost lanes end at a drop; a network
    whose ending lane is another one is refused with a message that says so.
    """
    tree = ET.parse(net_file)
    net = tree.getroot()
    by_id = {e.get("id"): e for e in net.iter("edge") if e.get("function") != "internal"}
    edges = list(edges) if edges else _chain(net)
    info = []
    for e in edges:
        if e not in by_id:
            raise ValueError(f"edge {e!r} is not in {net_file}")
        lanes = [ln for ln in by_id[e].iter("lane")]
        info.append((e, float(lanes[0].get("length")), len(lanes)))
    conns: Dict[Tuple[str, str], set] = {}
    for c in net.iter("connection"):
        if c.get("from") in by_id and c.get("to") in by_id:
            conns.setdefault((c.get("from"), c.get("to")), set()).add(int(c.get("fromLane")))
    drops = []
    for i in range(len(info) - 1):
        (a, _, na), (b, _, nb) = info[i], info[i + 1]
        continuing = conns.get((a, b), set())
        if not continuing:
            raise ValueError(f"edge {a} does not lead to edge {b}: give the edges in driving order")
        if nb < na:
            if continuing != set(range(nb)):
                raise ValueError(
                    f"at the end of edge {a} ({na} -> {nb} lanes) lanes {sorted(continuing)} continue; "
                    f"lanecast's road model has the leftmost lanes end (lanes 0..{nb - 1} continue). "
                    "Rebuild the network with explicit connections (see python/examples/lane_drop)"
                )
            drops.append(a)
    if road is None:
        links = [{"id": e, "length": length, "lanes": n} for e, length, n in info]
        starts = [sum(x[1] for x in info[:k]) for k in range(len(info))]
        road_dict = {
            "name": f"{Path(net_file).name}: {' -> '.join(edges)}",
            "length_unit": "m",
            "links": links,
            "drops": [
                {"after_link": a, "sign_distance": min(sign_distance, starts[edges.index(a)] + info[edges.index(a)][1])}
                for a in drops
            ],
        }
        return Route(road_dict, edges, [1.0] * len(edges))
    if isinstance(road, dict):
        road_dict = road
    else:
        import json

        road_dict = json.loads(Path(road).read_text())
    unit = 0.3048 if road_dict.get("length_unit") == "ft" else 1.0
    links = road_dict["links"]
    if len(links) != len(info):
        raise ValueError(f"the road has {len(links)} links but the route has {len(info)} edges ({', '.join(edges)})")
    scale = []
    for link, (e, length, n) in zip(links, info):
        metres = float(link["length"]) * unit
        if int(link["lanes"]) != n:
            raise ValueError(f"link {link['id']} has {link['lanes']} lanes but edge {e} has {n}")
        if abs(metres - length) > 0.02 * metres:
            raise ValueError(f"link {link['id']} is {metres:.1f} m long but edge {e} is {length:.1f} m (more than 2 % apart)")
        scale.append(metres / length)
    dropped = {d["after_link"] for d in road_dict.get("drops", [])}
    want = {links[edges.index(a)]["id"] for a in drops}
    if dropped != want:
        raise ValueError(f"the road drops lanes after links {sorted(dropped)} but the network after {sorted(want)}")
    return Route(road_dict, edges, scale)


def write_detectors(route: Route, additional_file: os.PathLike | str) -> List[Tuple[str, str, int]]:
    """Writes a SUMO additional file with an induction loop in the middle of
    every lane of every link of ``route``; returns (detector id, link id,
    lane) for :class:`DetectorRecorder`."""
    detectors, lines = [], ["<additional>"]
    unit = 0.3048 if route.road.get("length_unit") == "ft" else 1.0
    for link, edge, scale in zip(route.road["links"], route.edges, route.scale):
        pos = 0.5 * float(link["length"]) * unit / scale
        for lane in range(int(link["lanes"])):
            det = f"lanecast_{edge}_{lane}"
            detectors.append((det, str(link["id"]), lane))
            lines.append(
                f'    <inductionLoop id="{det}" lane="{edge}_{lane}" pos="{pos:.2f}" period="86400" file="{os.devnull}"/>'
            )
    lines.append("</additional>")
    Path(additional_file).write_text("\n".join(lines) + "\n")
    return detectors


class DetectorRecorder:
    """Detector records (detector, lane, time_s, speed_mps) from the loops of
    :func:`write_detectors`, through TraCI: the input of
    :func:`lanecast.fit_traffic`. The detector name is the link id, so the
    fitted parameters belong to the road's links."""

    def __init__(self, traci: Any, detectors: List[Tuple[str, str, int]]) -> None:
        self.traci = traci
        self.detectors = detectors
        self.records: Dict[str, list] = {"detector": [], "lane": [], "time_s": [], "speed_mps": []}
        self._last: Dict[str, set] = {det: set() for det, _, _ in detectors}

    def step(self) -> None:
        """Call once per simulation step: records the vehicles that entered a
        loop during it (entry time, speed)."""
        t = self.traci
        for det, link, lane in self.detectors:
            # A vehicle over the loop for several steps is listed in each.
            seen, self._last[det] = self._last[det], set()
            for veh, _length, entry, _exit, _type in t.inductionloop.getVehicleData(det):
                self._last[det].add(veh)
                if entry < 0 or veh in seen:
                    continue
                self.records["detector"].append(link)
                self.records["lane"].append(lane)
                self.records["time_s"].append(float(entry))
                self.records["speed_mps"].append(float(t.vehicle.getSpeed(veh)))


class AdvisoryController:
    """Drives the smart cars of a simulation with :class:`lanecast.Advisor`.

    Every ``period`` seconds each smart car (``is_smart(vehicle id)``) on the
    route is advised from its lane, road position, speed and the simulation
    time, with the leader and follower in the lane to its right for the
    safety check; on ``change_lanes`` it is asked to move one lane right
    (``changeLane``, which SUMO carries out when its own safety rules
    allow). Everyone else drives by SUMO's own model."""

    def __init__(self, traci: Any, route: Route, advisor: lanecast.Advisor, is_smart, period: float = 1.0) -> None:
        self.traci, self.route, self.advisor, self.is_smart = traci, route, advisor, is_smart
        self.period = float(period)
        self._next = 0.0
        self.evaluations = 0
        self.commands = 0

    def _neighbour(self, items) -> Optional[Tuple[float, float]]:
        if not items:
            return None
        veh, gap = min(items, key=lambda x: x[1])
        return (max(float(gap), 0.0), float(self.traci.vehicle.getSpeed(veh)))

    def step(self) -> None:
        """Call once per simulation step."""
        t = self.traci
        now = t.simulation.getTime()
        if now + 1e-9 < self._next:
            return
        self._next = now + self.period
        for veh in t.vehicle.getIDList():
            if not self.is_smart(veh):
                continue
            x = self.route.position(t.vehicle.getRoadID(veh), t.vehicle.getLanePosition(veh))
            lane = t.vehicle.getLaneIndex(veh)
            speed = t.vehicle.getSpeed(veh)
            if x is None or lane <= 0 or speed <= 0.0:
                continue
            lead = self._neighbour(t.vehicle.getRightLeaders(veh))
            lag = self._neighbour(t.vehicle.getRightFollowers(veh))
            seed = zlib.crc32(f"{veh}@{now:.3f}".encode())
            a = self.advisor.advise(lane, x, speed, now, lead=lead, lag=lag, seed=seed)
            self.evaluations += a.probability is not None
            if a.decision == "change_lanes":
                t.vehicle.changeLane(veh, lane - 1, self.period)
                self.commands += 1


def time_loss(tripinfo_file: os.PathLike | str, depart_from: float = 0.0) -> Tuple[float, int]:
    """Mean time loss (s) of the trips in a SUMO tripinfo file that departed
    at or after ``depart_from``, and their number. SUMO's timeLoss is the
    time lost against driving the route at the desired speed: the delay."""
    losses = [
        float(t.get("timeLoss"))
        for t in ET.parse(tripinfo_file).getroot().iter("tripinfo")
        if float(t.get("depart")) >= depart_from
    ]
    if not losses:
        raise ValueError(f"no trip in {tripinfo_file} departed after {depart_from} s: simulate longer")
    return sum(losses) / len(losses), len(losses)
