#!/usr/bin/env bash
# Times lanecast's input readers on generated inputs of growing size, to
# show that they are linear (10x the rows in about 10x the time):
# fit-traffic (detector records), lookup --points, and road validation
# (advise on a road of many links). Usage:
#   bash scripts/reader-bench.sh [path/to/lanecast] [folder for the data]
# Needs python3 and hyperfine (apt install hyperfine). The data (about
# 60 MB) is written outside the checkout by default.
set -euo pipefail
bin="${1:-target/release/lanecast}"
data="${2:-${TMPDIR:-/tmp}/lanecast-reader-bench}"
table="$(cd "$(dirname "$0")/.." && pwd)/tables/default.lct"
mkdir -p "$data"
python3 - "$data" <<'PY'
import json, random, sys, os
out = sys.argv[1]
random.seed(7)
for n in (100_000, 1_000_000):
    p = os.path.join(out, f"records_{n}.csv")
    if not os.path.exists(p):
        with open(p, "w") as f:
            f.write("detector,lane,time_s,speed_mps\n")
            t = {}
            for i in range(n):
                k = (1 + i % 4, i % 3)
                t[k] = t.get(k, 0.0) + 1.0 + random.random() * 3
                f.write(f"{k[0]},{k[1]},{t[k]:.3f},{25 + random.random() * 5:.2f}\n")
    p = os.path.join(out, f"points_{n}.csv")
    if not os.path.exists(p):
        with open(p, "w") as f:
            f.write("mu,sigma,d\n")
            for i in range(n):
                f.write(f"{random.uniform(-6, 2):.6f},{random.uniform(0, 2):.6f},{random.uniform(0, 1):.6f}\n")
for n in (10_000, 100_000):
    p = os.path.join(out, f"road_{n}.json")
    if not os.path.exists(p):
        links = [{"id": f"L{i}", "length": 100.0, "lanes": 2} for i in range(n - 1)]
        links.append({"id": f"L{n - 1}", "length": 100.0, "lanes": 1})
        drops = [{"after_link": f"L{n - 2}", "sign_distance": 500}]
        json.dump({"name": "long", "length_unit": "m", "links": links, "drops": drops}, open(p, "w"))
with open(os.path.join(out, "params.csv"), "w") as f:
    f.write("link,lane,start_s,end_s,speed_mps,mu_t,sigma,count,flag\n")
PY
cd "$data"
cmds=()
for n in 100000 1000000; do
    cmds+=("$bin fit-traffic records_$n.csv -o fitted_$n.csv")
    cmds+=("$bin lookup $table --points points_$n.csv")
done
for n in 10000 100000; do
    cmds+=("$bin advise --road road_$n.json --params params.csv --lane 1 --position 10 --speed 25 --time 1")
done
hyperfine -N -w 1 -r 5 -i "${cmds[@]}"
