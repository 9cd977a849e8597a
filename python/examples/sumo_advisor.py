"""Drive the smart cars of a SUMO lane drop with lanecast's advisory.

    python sumo_advisor.py --net lane_drop/lane_drop.net.xml
    python sumo_advisor.py --net road.net.xml --road ../../examples/i81.json

The road (links, lane counts, where lanes end) is read from the network, or
checked against it with --road. Per seed: a training run records every
lane's headways and speeds at detectors and fits the traffic parameters
(lanecast.fit_traffic); then the same demand runs twice on the evaluation
seed, without and with advice to the smart cars (lanecast.Advisor through
TraCI). It prints each run's mean delay (SUMO's timeLoss) and the paired
difference.
"""

import argparse
import tempfile
from pathlib import Path

import lanecast
from lanecast import sumo as ls


def routes(path, route, flow, smart_share, end):
    first, last = route.edges[0], route.edges[-1]
    Path(path).write_text(f"""<routes>
    <vType id="car"/>
    <vType id="smart" color="0,160,255"/>
    <flow id="car" type="car" from="{first}" to="{last}" begin="0" end="{end}" vehsPerHour="{flow * (1 - smart_share):.1f}" departLane="random" departSpeed="max"/>
    <flow id="smart" type="smart" from="{first}" to="{last}" begin="0" end="{end}" vehsPerHour="{flow * smart_share:.1f}" departLane="random" departSpeed="max"/>
</routes>
""")


def simulate(traci, a, files, seed, route, advisor=None, detectors=None):
    """One run: returns (mean delay, trips), the detector records (with
    ``detectors``) and the controller (with ``advisor``)."""
    tripinfo = files / f"{seed}-{'with' if advisor else 'without'}.tripinfo.xml"
    traci.start([ls.sumo_binary("sumo"), "-n", a.net, "-r", str(files / "demand.rou.xml"),
                 "-a", str(files / "detectors.add.xml"), "--seed", str(seed), "--end", str(a.end),
                 "--tripinfo-output", str(tripinfo), "--no-step-log", "true", "--no-warnings", "true"])
    recorder = detectors and ls.DetectorRecorder(traci, detectors)
    control = advisor and ls.AdvisoryController(traci, route, advisor, lambda v: v.startswith("smart"))
    while traci.simulation.getTime() < a.end:
        traci.simulationStep()
        for hook in (recorder, control):
            if hook:
                hook.step()
    traci.close()
    return ls.time_loss(tripinfo, depart_from=a.warmup), recorder and recorder.records, control


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--net", required=True, help="SUMO network (.net.xml)")
    p.add_argument("--road", help="road JSON to check against the network (default: read it from the network)")
    p.add_argument("--edges", help="the carriageway's edges in order, comma-separated (default: the network's one chain)")
    p.add_argument("--flow", type=float, default=3600, help="demand (veh/h)")
    p.add_argument("--smart-share", type=float, default=0.7, help="share of smart (advised) cars")
    p.add_argument("--threshold", type=float, default=0.9, help="advise a lane change below this P")
    p.add_argument("--end", type=float, default=900, help="simulated seconds per run")
    p.add_argument("--warmup", type=float, default=120, help="trips departing before this are not counted")
    p.add_argument("--interval", type=float, default=300, help="traffic parameter interval (s)")
    p.add_argument("--seeds", default="1", help="evaluation seeds, comma-separated (training seed: seed + 1000)")
    p.add_argument("--libsumo", action="store_true", help="SUMO in this process (pip install libsumo)")
    a = p.parse_args()

    traci = ls.import_traci(a.libsumo)
    route = ls.route_from_net(a.net, a.edges.split(",") if a.edges else None, road=a.road)
    print(f"road: {route.road.get('name', '?')}: {len(route.edges)} links, "
          f"{len(route.road['drops'])} lane drops; {a.smart_share:.0%} smart cars, {a.flow:.0f} veh/h")
    print("seed  without advice  with advice  difference  (mean delay per trip, s)")
    diffs = []
    with tempfile.TemporaryDirectory() as tmp:
        files = Path(tmp)
        routes(files / "demand.rou.xml", route, a.flow, a.smart_share, a.end)
        detectors = ls.write_detectors(route, files / "detectors.add.xml")
        for seed in (int(s) for s in a.seeds.split(",")):
            _, records, _ = simulate(traci, a, files, seed + 1000, route, detectors=detectors)
            params = lanecast.fit_traffic(records, interval=a.interval, min_count=10, as_frame=False)
            advisor = lanecast.Advisor(route.road, params, threshold=a.threshold)
            (base, n), _, _ = simulate(traci, a, files, seed, route)
            (adv, m), _, c = simulate(traci, a, files, seed, route, advisor)
            diffs.append(adv - base)
            print(f"{seed:4d}  {base:14.2f}  {adv:11.2f}  {adv - base:+10.2f}  "
                  f"({n} and {m} trips; {c.commands} lane changes advised)")
    print(f"mean paired difference: {sum(diffs) / len(diffs):+.2f} s per trip over {len(diffs)} seeds")


if __name__ == "__main__":
    main()
