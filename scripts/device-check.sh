#!/usr/bin/env bash
# The GPU check, run on the GPU machine from the repository root with the
# payload of scripts/device-prep.sh in device-payload/ (no toolchain, no
# network needed):
#
#     bash scripts/device-check.sh
#
# 1. unpacks the Vulkan loader when the machine has none, finds NVIDIA's ICD;
# 2. refuses to go on unless an adapter whose name contains
#    $LANECAST_DEVICE_ADAPTER (default NVIDIA) opens;
# 3. runs the GPU tests (WGSL kernels bit for bit, tables byte for byte);
# 4. `bench` on reference, default and high, CPU (all cores) and GPU in the
#    same run, with the work counts, and default without the normal cache;
# 5. generates `default` at 10^6 paths on the GPU and compares its payload
#    CRC with a CPU run (a shard of both when the CPU cannot finish in time);
# 6. generates `high` at 10^7 paths on the GPU.
#
# Each step has its own deadline and the whole check stays inside 8 minutes.
# At most 8 small files are left under $OUT. Exit 1 on any failure or
# mismatch. LANECAST_DEVICE_SCALE=small shrinks every workload (for a dry run
# on lavapipe: LANECAST_DEVICE_ADAPTER=llvmpipe).
set -uo pipefail
cd "$(dirname "$0")/.."
P=device-payload
OUT="${OUT:-/tmp/lanecast-device-check}"
mkdir -p "$OUT"
exec > >(tee "$OUT/device-check.log") 2>&1
WANT="${LANECAST_DEVICE_ADAPTER:-NVIDIA}"
SCALE="${LANECAST_DEVICE_SCALE:-full}"
B="$P/lanecast"
WORK="$(mktemp -d)"
START=$SECONDS
BUDGET=470
failures=0
SUMMARY="$OUT/summary.txt"
: >"$SUMMARY"

note() { echo "$*" | tee -a "$SUMMARY"; }
left() { echo $((BUDGET - (SECONDS - START))); }
# step NAME DEADLINE CMD...: runs CMD under min(DEADLINE, time left); with
# STEP_OUT=FILE, CMD's standard output goes to FILE.
step() {
    local name=$1 limit=$2
    shift 2
    local rest
    rest=$(left)
    [ "$limit" -gt "$rest" ] && limit=$rest
    if [ "$limit" -le 5 ]; then
        note "$name: SKIPPED (the 8-minute budget is spent)"
        failures=$((failures + 1))
        return 1
    fi
    echo "== $name (deadline ${limit} s)"
    local t0=$SECONDS
    if [ -n "${STEP_OUT:-}" ]; then
        timeout --kill-after=5 "$limit" "$@" >"$STEP_OUT"
    else
        timeout --kill-after=5 "$limit" "$@"
    fi
    local rc=$?
    local took=$((SECONDS - t0))
    if [ $rc = 0 ]; then
        note "$name: ok in ${took} s"
    elif [ $rc = 124 ] || [ $rc = 137 ]; then
        note "$name: TIMED OUT after ${took} s"
    else
        note "$name: FAILED (exit $rc) after ${took} s"
    fi
    return $rc
}
fail() {
    failures=$((failures + 1))
}

[ -x "$B" ] && [ -x "$P/gpu-tests" ] || {
    echo "device-check: $P/ lacks the binaries; run scripts/device-prep.sh here first and carry $P" >&2
    exit 1
}

echo "== Vulkan loader and driver"
if ! ldconfig -p | grep -q 'libvulkan\.so\.1'; then
    for f in "$P"/deb/*.deb; do dpkg -x "$f" /; done
    ldconfig
    ldconfig -p | grep -q 'libvulkan\.so\.1' || { echo "device-check: the Vulkan loader did not install" >&2; exit 1; }
    echo "unpacked the Vulkan loader from $P/deb"
fi
if [ -z "${VK_DRIVER_FILES:-}" ] && [[ "${WANT,,}" == *nvidia* ]]; then
    for icd in /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json \
        /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json; do
        if [ -f "$icd" ]; then
            export VK_DRIVER_FILES="$icd"
            break
        fi
    done
    [ -n "${VK_DRIVER_FILES:-}" ] || { echo "device-check: no NVIDIA Vulkan ICD found" >&2; exit 1; }
    echo "ICD: $VK_DRIVER_FILES"
fi
export WGPU_BACKEND="${WGPU_BACKEND:-vulkan}"
if [ -z "${XDG_RUNTIME_DIR:-}" ] || [ ! -d "$XDG_RUNTIME_DIR" ]; then
    XDG_RUNTIME_DIR="$(mktemp -d)"
    chmod 700 "$XDG_RUNTIME_DIR"
    export XDG_RUNTIME_DIR
fi
command -v nvidia-smi >/dev/null && nvidia-smi -L
nproc

if [ "$SCALE" = small ]; then
    BENCH_SAMPLES=(2048 1024 256)
    DEFAULT_PATHS=20000
    SHARD_PATHS=4000
    HIGH_PATHS=2000
else
    BENCH_SAMPLES=(100000 20000 10000)
    DEFAULT_PATHS=1000000
    SHARD_PATHS=100000
    HIGH_PATHS=10000000
fi

# 2. The adapter must be the one asked for.
step "adapter $WANT" 60 "$B" bench --grid 'mu=-1:0:0.5;sigma=0.5;d=0:1:0.5' --samples 64 \
    --backends gpu --adapter "$WANT" || {
    note "device-check: no adapter matching '$WANT' opened; stopping"
    exit 1
}

# 3. GPU tests (they open wgpu's preferred adapter: the only one here).
LANECAST_REQUIRE_GPU=1 step "gpu tests" 120 "$P/gpu-tests" --test-threads 1 --skip cli_gpu:: gpu:: || fail

# 4. Benchmarks, CPU and GPU in one process each.
i=0
for grid in reference default high; do
    STEP_OUT="$OUT/bench-$grid.json" step "bench $grid (${BENCH_SAMPLES[$i]} paths)" 60 \
        "$B" bench --grid "$grid" --samples "${BENCH_SAMPLES[$i]}" --backends cpu,gpu \
        --adapter "$WANT" --json || fail
    i=$((i + 1))
done
# The GPU's normal cache off (on by default on hardware GPUs): is it a win there?
LANECAST_GPU_NORMAL_CACHE=0 STEP_OUT="$OUT/bench-default-nocache.json" \
    step "bench default without the normal cache" 60 "$B" bench --grid default \
    --samples "${BENCH_SAMPLES[1]}" --backends gpu --adapter "$WANT" --json || fail

# The performance model of docs/BENCHMARKS.md ("A performance model"):
# SM-clocks per headway at the ALU limit (normals cached / computed), the
# headways per path of each grid, an H100 SXM5's 132 SMs at 1.98 GHz.
# model NAME FILE GRID_HEADWAYS_PER_PATH PATHS GOAL: the prediction beside
# the generation time the table's provenance records.
model() {
    local wall
    wall=$("$B" inspect "$2" --json 2>/dev/null | sed -n 's/.*"wall_time_s": \([0-9.e+-]*\).*/\1/p' | head -1)
    note "$(awk -v n="$1" -v w="${wall:-nan}" -v h="$3" -v p="$4" -v g="$5" 'BEGIN {
        rate = 132 * 1.98e9; t1 = h * p * 0.773 / rate; t2 = h * p * 1.953 / rate;
        printf "%s: measured %s s; model (H100 SXM5, ALU limit) %.3g s with the normal cache, %.3g s without (the goal at full scale: <= %s)", n, w, t1, t2, g }')"
}

# 5. default at 10^6 paths: GPU, then the CPU; a shard of both if the CPU is too slow.
crc() { "$B" inspect "$1" --json | sed -n 's/.*"payload_crc32": "\([0-9a-f]*\)".*/\1/p'; }
step "generate default ${DEFAULT_PATHS} paths on the GPU" 60 "$B" generate --grid default \
    --samples "$DEFAULT_PATHS" --backend gpu --adapter "$WANT" -q -o "$WORK/default-gpu.lct" || fail
if [ -f "$WORK/default-gpu.lct" ]; then
    if step "generate default ${DEFAULT_PATHS} paths on the CPU" 150 "$B" generate --grid default \
        --samples "$DEFAULT_PATHS" --backend cpu -q -o "$WORK/default-cpu.lct"; then
        g=$(crc "$WORK/default-gpu.lct")
        c=$(crc "$WORK/default-cpu.lct")
    else
        note "comparing a shard of paths 0..$SHARD_PATHS instead"
        step "shard on the GPU" 30 "$B" generate --grid default --samples "$DEFAULT_PATHS" \
            --paths "0..$SHARD_PATHS" --backend gpu --adapter "$WANT" -q -o "$WORK/shard-gpu.lct" || fail
        step "shard on the CPU" 60 "$B" generate --grid default --samples "$DEFAULT_PATHS" \
            --paths "0..$SHARD_PATHS" --backend cpu -q -o "$WORK/shard-cpu.lct" || fail
        g=$(crc "$WORK/shard-gpu.lct" 2>/dev/null)
        c=$(crc "$WORK/shard-cpu.lct" 2>/dev/null)
    fi
    if [ -n "$g" ] && [ "$g" = "$c" ]; then
        note "payload CRC: GPU $g = CPU $c: identical"
    else
        note "payload CRC: GPU '$g' vs CPU '$c': MISMATCH"
        fail
    fi
    "$B" inspect "$WORK/default-gpu.lct" --json >"$OUT/default-gpu-inspect.json" || fail
    model "default ${DEFAULT_PATHS} paths on the GPU" "$WORK/default-gpu.lct" 19570 "$DEFAULT_PATHS" "0.5 s for 10^6 paths"
fi

# 6. high at 10^7 paths on the GPU.
step "generate high ${HIGH_PATHS} paths on the GPU" 150 "$B" generate --grid high \
    --samples "$HIGH_PATHS" --backend gpu --adapter "$WANT" -q -o "$WORK/high-gpu.lct" || fail
if [ -f "$WORK/high-gpu.lct" ]; then
    "$B" inspect "$WORK/high-gpu.lct" >"$OUT/high-gpu-inspect.txt"
    model "high ${HIGH_PATHS} paths on the GPU" "$WORK/high-gpu.lct" 38908 "$HIGH_PATHS" "10 s for 10^7 paths"
fi

rm -rf "$WORK"
note "device-check: $failures failure(s) in $((SECONDS - START)) s"
[ "$failures" = 0 ]
