#!/usr/bin/env bash
# Prepares the GPU check for an offline GPU machine (the `device` tool's
# H100/H200: x86-64, no Rust toolchain, no network, no Vulkan loader).
# Run here, in the repository; then, there, from the repository root:
#     bash scripts/device-check.sh
# with `device-payload` named in the call's carry list.
#
# It builds and strips the release binary and the GPU test binary without
# the `fonts` feature (so they need only the C runtime), downloads the
# Vulkan loader package with `apt-get download` (amd64, whatever this
# machine is), and checks with ldd that the binaries need nothing else.
# Everything goes to device-payload/ (git-ignored).
set -euo pipefail
cd "$(dirname "$0")/.."
P=device-payload
FEATURES=(--no-default-features --features cli,gpu)
rm -rf "$P"
mkdir -p "$P/deb"

echo "== release binary (features cli,gpu: no system fonts)"
cargo build --release --quiet "${FEATURES[@]}" --bin lanecast
cp target/release/lanecast "$P/lanecast"
strip "$P/lanecast"

echo "== GPU tests: the core test binary (tests/lanecast/), its gpu module run on the device"
exe=$(cargo test --release --quiet "${FEATURES[@]}" --test lanecast --no-run --message-format=json \
    | python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    t = m.get("target", {})
    # The test target, not the `lanecast` binary built beside it for the CLI tests.
    if m.get("reason") == "compiler-artifact" and m.get("executable") and t.get("name") == "lanecast" and "test" in t.get("kind", []):
        print(m["executable"])
')
[ -n "$exe" ] || { echo "device-prep: cargo did not report the lanecast test binary" >&2; exit 1; }
cp "$exe" "$P/gpu-tests"
strip "$P/gpu-tests"

echo "== Vulkan loader (apt-get download, amd64)"
lists=$(mktemp -d)
mkdir -p "$lists/partial"
apt_opts=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 "-oDir::State::Lists=$lists")
apt-get "${apt_opts[@]}" update -qq
(cd "$P/deb" && apt-get "${apt_opts[@]}" download libvulkan1)
rm -rf "$lists"
ls "$P"/deb/*.deb >/dev/null

echo "== ldd: only the C runtime may be needed"
allowed='^(linux-vdso\.so|libc\.so|libm\.so|libgcc_s\.so|libdl\.so|libpthread\.so|librt\.so|ld-linux-x86-64\.so)'
bad=0
for b in "$P/lanecast" "$P/gpu-tests"; do
    while read -r lib _; do
        [ -z "$lib" ] && continue
        if ! [[ "$(basename "$lib")" =~ $allowed ]]; then
            echo "device-prep: $b needs $lib, which the GPU machine may lack" >&2
            bad=1
        fi
    done < <(ldd "$b" | sed 's/^[[:space:]]*//' | grep -v 'statically linked')
done
[ "$bad" = 0 ] || exit 1

size=$(du -sm "$P" | cut -f1)
echo "device-prep: $P is ${size} MiB:"
ls -l "$P" "$P/deb"
if [ "$size" -gt 40 ]; then
    echo "device-prep: the payload is over 40 MiB; a device call carries 64 MiB with the working tree" >&2
    exit 1
fi
