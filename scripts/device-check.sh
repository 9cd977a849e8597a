#!/usr/bin/env bash
# The GPU check to run when a machine with a real GPU is available (e.g. the
# `device` tool's H100/H200): build, `lanecast bench`, generate the `default`
# (10^6 paths) and `high` (10^7 paths) tables on the GPU, and compare the
# default table's payload with the CPU's byte for byte (payload CRC).
# Everything it prints goes to $OUT/device-check.log when OUT is set.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-/tmp/lanecast-device-check}"
mkdir -p "$OUT"
exec > >(tee "$OUT/device-check.log") 2>&1
export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}"
nvidia-smi -L || true
cargo build --release --quiet
B=target/release/lanecast
echo "== bench (default grid, 100000 paths, GPU only) and kernel agreement on a small grid"
$B bench --grid default --samples 100000 --backends gpu
$B bench --grid reference --samples 20000
echo "== default grid, 10^6 paths, GPU"
$B generate --grid default --samples 1000000 --backend gpu -o "$OUT/default-gpu.lct"
echo "== default grid, 10^6 paths, CPU (all cores)"
$B generate --grid default --samples 1000000 --backend cpu -o "$OUT/default-cpu.lct"
g=$($B inspect "$OUT/default-gpu.lct" --json | grep payload_crc32)
c=$($B inspect "$OUT/default-cpu.lct" --json | grep payload_crc32)
echo "GPU $g / CPU $c"
[ "$g" = "$c" ] && echo "payloads identical" || echo "PAYLOADS DIFFER"
echo "== high grid, 10^7 paths, GPU"
$B generate --grid high --samples 10000000 --backend gpu -o "$OUT/high-gpu.lct"
rm -f "$OUT"/*.lct
