/* The firmware's main: reads a table and a batch of inputs from the host
 * through semihosting, answers every input with the reader it was linked
 * with, and writes the answers and what they cost.
 *
 * Files, in QEMU's working folder (scripts/embedded-qemu.sh writes and
 * reads them):
 *   table.lct   the table, as `lanecast export --format lct` wrote it
 *   input.bin   u32 kind (1 points, 2 cases), u32 count, u32 fields (3 or 7),
 *               u32 0, then count x fields little-endian f64
 *   output.bin  per input: u32 status, u32 clamp flags, f64 probability
 *               (a float evaluator's answer widened exactly)
 *   stats.txt   key=value lines: the timer ticks spent in the reader, the
 *               calibration, the stack high-water mark
 *
 * Costs come from the CMSDK APB timer 0, which QEMU drives from its
 * virtual clock; run with -icount shift=10 that clock advances 1024 ns per
 * guest instruction and the timer ticks every 40 ns (25 MHz), so
 * instructions = ticks x 40 / 1024. QEMU counts instructions; it does not
 * model cycles. */
#include <stdint.h>
#include <string.h>

#include "reader.h"
#include "semihost.h"

#define TABLE_MAX (8u << 20)
#define INPUT_MAX (4u << 20)
#define STACK_PAINT 0xA5A5A5A5u

extern uint32_t __stack_bottom, __stack_top;

__attribute__((section(".host"), aligned(16))) static uint8_t table[TABLE_MAX];
__attribute__((section(".host"), aligned(8))) static uint8_t input[INPUT_MAX];
__attribute__((section(".host"), aligned(8))) static uint8_t output[INPUT_MAX];

typedef struct {
    volatile uint32_t ctrl, value, reload, intstatus;
} cmsdk_timer;
#define TIMER0 ((cmsdk_timer *)0x40000000u)

static int err = -1;

static void say(const char *s) {
    if (err < 0) err = sh_open(":tt", 8);
    sh_write(err, s, strlen(s));
}

static char *put_u64(char *p, uint64_t v) {
    char tmp[21];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v);
    while (n) *p++ = tmp[--n];
    return p;
}

static char *put_kv(char *p, const char *key, uint64_t v) {
    size_t n = strlen(key);
    memcpy(p, key, n);
    p += n;
    *p++ = '=';
    p = put_u64(p, v);
    *p++ = '\n';
    return p;
}

/* Reads the whole of `path` into buf (at most max bytes); its length, or -1. */
static long slurp(const char *path, uint8_t *buf, size_t max) {
    int fd = sh_open(path, 1);
    long n;
    if (fd < 0) {
        say("firmware: cannot open ");
        say(path);
        say(" through semihosting\n");
        return -1;
    }
    n = sh_flen(fd);
    if (n < 0 || (unsigned long)n > max) {
        say("firmware: ");
        say(path);
        say(" is larger than the firmware's buffer for it\n");
        sh_close(fd);
        return -1;
    }
    if (sh_read(fd, buf, (size_t)n) != 0) {
        say("firmware: short read of ");
        say(path);
        say("\n");
        sh_close(fd);
        return -1;
    }
    sh_close(fd);
    return n;
}

static int spill(const char *path, const void *buf, size_t len) {
    int fd = sh_open(path, 5);
    if (fd < 0 || sh_write(fd, buf, len) != 0) {
        say("firmware: cannot write ");
        say(path);
        say("\n");
        return -1;
    }
    sh_close(fd);
    return 0;
}

static uint32_t rd32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint32_t now(void) { return TIMER0->value; }

/* A loop of exactly 2 x n + 1 instructions (subs, bne; the last bne falls
 * through), for the script to check the tick-to-instruction rate. */
static void __attribute__((noinline)) known_loop(uint32_t n) {
    __asm__ volatile("1:\n\tsubs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
}

static uint32_t sp_now(void) {
    uint32_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

int main(void) {
    long table_len, input_len;
    uint32_t kind, count, fields, i, t0, t1, overhead = 0xffffffffu, calib;
    uint32_t sp, *w;
    uint64_t ticks = 0, worst = 0;
    int failures = 0;
    static char stats[512];
    char *s = stats;

    TIMER0->ctrl = 0;
    TIMER0->reload = 0xffffffffu;
    TIMER0->value = 0xffffffffu;
    TIMER0->ctrl = 1;

    table_len = slurp("table.lct", table, TABLE_MAX);
    if (table_len < 0) return 1;
    input_len = slurp("input.bin", input, INPUT_MAX);
    if (input_len < 16) {
        if (input_len >= 0) say("firmware: input.bin is shorter than its header\n");
        return 1;
    }
    kind = rd32(input);
    count = rd32(input + 4);
    fields = rd32(input + 8);
    if (!((kind == 1 && fields == 3) || (kind == 2 && fields == 7)) ||
        (uint64_t)count * fields * 8u != (uint64_t)input_len - 16u ||
        (uint64_t)count * 16u > INPUT_MAX) {
        say("firmware: input.bin's header does not match its length\n");
        return 1;
    }

    /* The cost of reading the timer twice, the least of a few tries. */
    for (i = 0; i < 16; i++) {
        t0 = now();
        t1 = now();
        if (t0 - t1 < overhead) overhead = t0 - t1;
    }
    t0 = now();
    known_loop(100000);
    t1 = now();
    calib = t0 - t1 - overhead;

    /* Paint the stack below this frame, open the table and run the batch
     * (nothing else runs in between), find how deep the reader went. */
    sp = sp_now();
    for (w = &__stack_bottom; (uint32_t)w < sp; w++) *w = STACK_PAINT;
    if (reader_open(table, (size_t)table_len) != 0) {
        say("firmware: the reader refuses table.lct\n");
        return 1;
    }
    for (i = 0; i < count; i++) {
        const uint8_t *in = input + 16 + (size_t)i * fields * 8u;
        uint8_t *out = output + (size_t)i * 16u;
        double q[7], p64;
        real_t r[7], p = 0;
        unsigned clamped = 0, k;
        int st;
        uint32_t dt;
        memcpy(q, in, fields * 8u);
        /* To the reader's precision before the clock starts (a double to
         * float conversion is a library call on a Cortex-M4F). */
        for (k = 0; k < fields; k++) r[k] = (real_t)q[k];
        if (kind == 1) {
            t0 = now();
            st = reader_lookup(r[0], r[1], r[2], &p, &clamped);
            t1 = now();
        } else {
            t0 = now();
            st = reader_prob(r, &p);
            t1 = now();
        }
        dt = t0 - t1 - overhead;
        ticks += dt;
        if (dt > worst) worst = dt;
        if (st != 0) failures++;
        memcpy(out, &st, 4);
        memcpy(out + 4, &clamped, 4);
        p64 = (double)p;
        memcpy(out + 8, &p64, 8);
    }
    for (w = &__stack_bottom; (uint32_t)w < sp && *w == STACK_PAINT; w++) {
    }

    s = put_kv(s, "count", count);
    s = put_kv(s, "failures", (uint64_t)failures);
    s = put_kv(s, "ticks", ticks);
    s = put_kv(s, "ticks_max", worst);
    s = put_kv(s, "timer_overhead_ticks", overhead);
    s = put_kv(s, "calibration_ticks", calib);
    s = put_kv(s, "calibration_instructions", 2u * 100000u + 1u);
    s = put_kv(s, "stack_bytes", sp - (uint32_t)w);
    s = put_kv(s, "table_bytes", (uint64_t)table_len);
    if (spill("output.bin", output, (size_t)count * 16u) != 0) return 1;
    if (spill("stats.txt", stats, (size_t)(s - stats)) != 0) return 1;
    return 0;
}
