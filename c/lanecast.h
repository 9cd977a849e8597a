/*
 * lanecast.h — a C99 reader for lanecast tables and the two-lane
 * (one lane change) evaluator of the Mehr & Eskandarian model.
 *
 * One .c/.h pair, no allocation, no global state, no libm; needs only
 * <stdint.h>, <stddef.h> and <string.h> (memcpy). It reads:
 *
 *   - a table artifact (.lct, docs/FORMAT.md): lct_parse() validates it
 *     completely (magic, version, header CRC, layout, provenance and payload
 *     CRCs, UTF-8 provenance, zero padding, every value) and rejects any
 *     malformed or truncated input with an error code;
 *   - the C header written by `lanecast export --format c`:
 *     lct_table_from_arrays().
 *
 * The evaluator performs the same double operations in the same order as
 * the Rust crate (src/interp.rs, src/model/), with its own logarithm
 * (lct_log, fdlibm's, as math::ln_f64). Compile with -ffp-contract=off
 * (GCC/Clang) so that no multiply-add is fused; with it the results are the
 * Rust evaluator's bit for bit, on x86-64 as on a Cortex-M4F
 * (scripts/embedded-qemu.sh checks both).
 */
#ifndef LANECAST_H
#define LANECAST_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The evaluator's arithmetic (lct_lookup, lct_two_lane): double by
 * default, the Rust crate's f64 path; compiled with -DLCT_EVAL_F32, float, the
 * Rust crate's single-precision path (lanecast::eval32), for MCUs whose FPU
 * has no double precision (a Cortex-M4F runs double in software: about
 * 36,000 instructions per evaluation against about 2,000 in float; see
 * docs/EMBEDDED.md). Either way the results are the Rust reader's of the
 * same precision, bit for bit. Parsing (lct_parse, lct_entry) is double in
 * both. */
#ifdef LCT_EVAL_F32
typedef float lct_real;
#else
typedef double lct_real;
#endif

/* Payload encodings (docs/FORMAT.md). */
enum lct_encoding {
    LCT_F32 = 0,
    LCT_F16 = 1,
    LCT_UNORM16 = 2,
    LCT_COUNTS = 3,
    LCT_UNORM8 = 4
};

/* Results of lct_parse / lct_table_from_arrays / lct_two_lane. */
enum lct_status {
    LCT_OK = 0,
    LCT_ERR_TRUNCATED = 1,     /* input ends before a structure it announces */
    LCT_ERR_MAGIC = 2,         /* not a lanecast table */
    LCT_ERR_VERSION = 3,       /* unknown format version */
    LCT_ERR_CRC = 4,           /* header, provenance or payload CRC mismatch */
    LCT_ERR_INCONSISTENT = 5,  /* header fields contradict each other */
    LCT_ERR_VALUE = 6,         /* an entry outside [0, 1] or NaN */
    LCT_ERR_INPUT = 7          /* a physical input is not valid */
};

/* One axis: values start + i*step, i = 0..count-1. */
typedef struct {
    double start;
    double step;
    uint32_t count;
} lct_axis;

/* A validated table over borrowed bytes. */
typedef struct {
    lct_axis mu, sigma, d;
    uint32_t encoding;          /* enum lct_encoding */
    uint64_t samples_per_cell;
    uint64_t path_count;        /* paths counted (counts encoding) */
    const uint8_t *payload;     /* entries, row-major (mu, sigma, d), d fastest */
} lct_table;

/* How lct_lookup and lct_two_lane_scheme read between the table's nodes
 * (interp::Scheme): LCT_CUBIC, the default, reads along constant
 * u = mu - ln d with limited cubic pieces in mu and sigma and linear in d;
 * LCT_TRILINEAR is plain trilinear (8 entries per point instead of 32). */
enum lct_scheme {
    LCT_CUBIC = 0,
    LCT_TRILINEAR = 1
};

/* A target lane: mean speed (m/s), mu_t and sigma of ln(time headway in s),
 * critical gap (m) and lane-change time (s). */
typedef struct {
    lct_real speed;
    lct_real mu_t;
    lct_real sigma;
    lct_real critical_gap;
    lct_real lane_change_time;
} lct_lane;

/* Which table coordinates were clamped. */
#define LCT_CLAMPED_MU 1u
#define LCT_CLAMPED_SIGMA 2u
#define LCT_CLAMPED_D 4u

/* Validates `len` bytes of an artifact and fills *out (which borrows them). */
int lct_parse(const uint8_t *bytes, size_t len, lct_table *out);

/* A table from the arrays of `lanecast export --format c`: axes = the
 * NAME_AXES array (mu, sigma, d: start, step, count), then the encoding,
 * samples and payload. Validates axes, size and values. */
int lct_table_from_arrays(lct_table *out, const double axes[9], uint32_t encoding,
                          uint64_t samples_per_cell, const uint8_t *payload,
                          size_t payload_len);

/* The entry at row-major index i as a probability. */
double lct_entry(const lct_table *t, size_t i);

/* P that a vehicle at ego_speed (m/s) gets into `lane` within `distance`
 * metres (one lane change), read by LCT_CUBIC. Writes the probability and
 * LCT_CLAMPED_* flags. */
int lct_two_lane(const lct_table *t, lct_real ego_speed, const lct_lane *lane,
                 lct_real distance, lct_real *probability, unsigned *clamped);
/* lct_two_lane with the scheme `scheme` (enum lct_scheme). */
int lct_two_lane_scheme(const lct_table *t, int scheme, lct_real ego_speed,
                        const lct_lane *lane, lct_real distance,
                        lct_real *probability, unsigned *clamped);
/* The table's probability at (mu, sigma, d) by `scheme` (interp::lookup):
 * mu and sigma outside the table are read at its edge, d outside its d
 * axis at the nearest value, with LCT_CLAMPED_* flags. LCT_ERR_INPUT for a
 * non-finite coordinate, sigma < 0, d outside [0, 1] or an unknown scheme. */
int lct_lookup(const lct_table *t, int scheme, lct_real mu, lct_real sigma, lct_real d,
               lct_real *probability, unsigned *clamped);

/* The natural logarithm the evaluator uses (fdlibm's, error below 1 ulp):
 * the same bits as the Rust crate's math::ln_f64 on every IEEE-754 machine.
 * lct_log(0) = -inf, lct_log(+inf) = +inf, NaN for x < 0 or NaN. */
double lct_log(double x);
/* The logarithm of the float evaluator: the Rust crate's math::ln32, bit
 * for bit. */
float lct_logf(float x);

/* A short English description of a status code. */
const char *lct_status_string(int status);

#ifdef __cplusplus
}
#endif

#endif /* LANECAST_H */
