#!/usr/bin/env bash
# Runs a lanecast reader on an emulated Cortex-M4F (QEMU's mps2-an386, FPU
# on) and prints what it answers, so that anyone can check the target
# against the host:
#
#   scripts/embedded-qemu.sh --reader rust|c --table FILE.lct (--points CSV | --cases CSV)
#                            [--precision f64|f32]
#
#   --reader rust   embedded/ on the no_std crate (liblanecast_embedded_example.a)
#   --reader c      c/lanecast.c, arm-none-eabi-gcc, newlib-nano, -ffp-contract=off
#   --table         an artifact of `lanecast export --format lct`
#   --points CSV    columns mu,sigma,d: prints mu,sigma,d,p as `lanecast lookup
#                   TABLE --points CSV` does (default cubic scheme)
#   --cases CSV     columns ego_speed,speed,mu_t,sigma,critical_gap,
#                   lane_change_time,distance: prints them and p, as `lanecast
#                   prob --ego-speed E --lane V,MU,S --delta 0 --s0 GAP
#                   --lane-change-time T --distance D` gives it
#   --precision     f64 (default: the host CLI's answers, software double on
#                   the M4F) or f32 (lanecast::eval32 / -DLCT_EVAL_F32: the
#                   FPU's single precision; the host's eval32 answers)
#   --timeout S     stop QEMU after S seconds (default 120)
#   --build-dir DIR where the firmware is built (default target/embedded-qemu)
#
# Every p is the shortest decimal that parses back to the target's exact
# f64. The last line on stderr is JSON: flash_bytes (the reader's code and
# constants, without the table), table_bytes, ram_bytes (the reader's
# .data + .bss + the stack high-water mark of its calls) and instructions
# per lookup or per evaluation, counted by QEMU (-icount; QEMU does not
# model cycles). Installs qemu-system-arm, gcc-arm-none-eabi and
# libnewlib-arm-none-eabi with apt when they are missing.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
QEMU_DIR="$ROOT/embedded/qemu"
ICOUNT_SHIFT=10

die() { echo "embedded-qemu: $*" >&2; exit 2; }

reader="" table="" points="" cases="" timeout_s=120 build="$ROOT/target/embedded-qemu" precision=f64
while [ $# -gt 0 ]; do
    case "$1" in
        --reader) reader="${2:-}"; shift 2 ;;
        --table) table="${2:-}"; shift 2 ;;
        --points) points="${2:-}"; shift 2 ;;
        --cases) cases="${2:-}"; shift 2 ;;
        --timeout) timeout_s="${2:-}"; shift 2 ;;
        --precision) precision="${2:-}"; shift 2 ;;
        --build-dir) build="${2:-}"; shift 2 ;;
        -h|--help) sed -n '2,34p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown argument '$1' (see --help)" ;;
    esac
done
case "$reader" in
    rust|c) ;;
    "") die "--reader rust|c is required" ;;
    *) die "--reader must be rust or c, not '$reader'" ;;
esac
case "$precision" in
    f64) PREC_FLAGS=() ;;
    f32) PREC_FLAGS=(-DREADER_F32 -DLCT_EVAL_F32) ;;
    *) die "--precision must be f64 or f32, not '$precision'" ;;
esac
[ -n "$table" ] || die "--table FILE.lct is required (write one with lanecast export --format lct)"
[ -f "$table" ] && [ -r "$table" ] || die "cannot read the table $table"
if [ -n "$points" ] && [ -n "$cases" ]; then die "give --points or --cases, not both (one run answers one kind)"; fi
if [ -n "$points" ]; then kind=points input="$points"
elif [ -n "$cases" ]; then kind=cases input="$cases"
else die "give --points CSV or --cases CSV"; fi
[ -f "$input" ] || die "cannot read $input"
table_size=$(wc -c < "$table")
# The firmware's table buffer (harness.c, TABLE_MAX): 8 MiB of the PSRAM.
[ "$table_size" -le 8388608 ] || die "$table is $table_size bytes; the firmware holds tables up to 8 MiB: export a smaller grid (lanecast export --mu-range ... --d-step ...), as a microcontroller would carry"
case "$timeout_s" in ''|*[!0-9]*) die "--timeout takes whole seconds, not '$timeout_s'" ;; esac

# The tools, from apt when missing (as root, or with sudo).
need=()
command -v qemu-system-arm >/dev/null 2>&1 || need+=(qemu-system-arm)
command -v arm-none-eabi-gcc >/dev/null 2>&1 || need+=(gcc-arm-none-eabi)
[ -f /usr/lib/arm-none-eabi/lib/thumb/v7e-m+fp/hard/libc_nano.a ] || need+=(libnewlib-arm-none-eabi)
if [ ${#need[@]} -gt 0 ]; then
    SUDO=""
    if [ "$(id -u)" != 0 ]; then
        command -v sudo >/dev/null 2>&1 || die "missing ${need[*]}: install them with apt (as root)"
        SUDO="sudo"
    fi
    echo "embedded-qemu: installing ${need[*]} with apt" >&2
    { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"; } >&2 \
        || die "apt could not install ${need[*]}"
fi
command -v python3 >/dev/null 2>&1 || die "python3 is needed for the host side (CSV to IEEE bits and back)"

# The firmware: the harness (startup, semihosting, timer) + one reader, and
# the harness alone, whose size is subtracted.
mkdir -p "$build"
CFLAGS=(-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os -g
        -std=c99 -Wall -Wextra -Werror -ffp-contract=off -ffunction-sections -fdata-sections
        -I"$ROOT/c" -I"$QEMU_DIR")
LDFLAGS=(-nostartfiles --specs=nano.specs -Wl,--gc-sections -Wl,-z,noexecstack -T "$QEMU_DIR/mps2-an386.ld")
HARNESS=("$QEMU_DIR/startup.c" "$QEMU_DIR/semihost.c" "$QEMU_DIR/harness.c")
link() { # OUT SOURCES...
    local out="$1"; shift
    arm-none-eabi-gcc "${CFLAGS[@]}" ${PREC_FLAGS[@]+"${PREC_FLAGS[@]}"} "${HARNESS[@]}" "$@" "${LDFLAGS[@]}" -Wl,-Map="$out.map" -o "$out" >&2 \
        || die "building $(basename "$out") failed"
}
case "$reader" in
    c) link "$build/fw-c-$precision.elf" "$QEMU_DIR/reader_c.c" "$ROOT/c/lanecast.c" ;;
    rust)
        rustup target list --installed 2>/dev/null | grep -q thumbv7em-none-eabihf \
            || rustup target add thumbv7em-none-eabihf >&2 \
            || die "the Rust target thumbv7em-none-eabihf is missing (rustup target add thumbv7em-none-eabihf)"
        cargo build --quiet --manifest-path "$ROOT/embedded/Cargo.toml" --release --target thumbv7em-none-eabihf >&2 \
            || die "building the no_std reader (embedded/) failed"
        # newlib and libgcc before the Rust archive: the harness's memcpy and
        # 64-bit division come from them, as in the reader-less build, so
        # that the difference is the Rust reader's own code.
        link "$build/fw-rust-$precision.elf" "$QEMU_DIR/reader_rust.c" -lc -lgcc \
            "$ROOT/embedded/target/thumbv7em-none-eabihf/release/liblanecast_embedded_example.a" ;;
esac
link "$build/fw-none-$precision.elf" "$QEMU_DIR/reader_none.c"
fw="$build/fw-$reader-$precision"
arm-none-eabi-size -A "$fw.elf" > "$fw.size"
arm-none-eabi-size -A "$build/fw-none-$precision.elf" > "$build/fw-none-$precision.size"

# One run in a scratch folder: QEMU's semihosting reads and writes there.
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cp "$table" "$work/table.lct"
python3 "$QEMU_DIR/hostio.py" pack "$kind" "$input" "$work/input.bin"
set +e
(
    cd "$work"
    timeout "$timeout_s" qemu-system-arm -machine mps2-an386 -cpu cortex-m4 \
        -nographic -monitor none -serial null \
        -semihosting-config enable=on,target=native \
        -icount shift=$ICOUNT_SHIFT,align=off,sleep=off \
        -kernel "$fw.elf"
) >&2
rc=$?
set -e
if [ $rc = 124 ]; then die "QEMU did not finish within $timeout_s s (--timeout to give it longer)"; fi
if [ $rc != 0 ]; then die "the firmware failed (QEMU exit $rc; its message is above)"; fi
python3 "$QEMU_DIR/hostio.py" unpack "$kind" "$input" "$work/output.bin"
python3 "$QEMU_DIR/hostio.py" report "$kind" "$reader" "$precision" "$fw.size" \
    "$build/fw-none-$precision.size" "$work/stats.txt" "$ICOUNT_SHIFT"
