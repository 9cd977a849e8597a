/* What the harness asks of a reader: one table, validated once, then point
 * lookups (default cubic scheme) and one-lane-change evaluations. One
 * adapter per reader: reader_c.c (c/lanecast.c), reader_rust.c (the no_std
 * crate in embedded/), reader_none.c (nothing: the size baseline). */
#ifndef LANECAST_QEMU_READER_H
#define LANECAST_QEMU_READER_H

#include <stddef.h>
#include <stdint.h>

/* The evaluator's precision: double, or float with -DREADER_F32 (the
 * Rust reader's *_f32 functions, the C reader built with -DLCT_EVAL_F32). */
#ifdef READER_F32
typedef float real_t;
#else
typedef double real_t;
#endif

/* 0 when the `len` bytes are a valid table, which stays in use. */
int reader_open(const uint8_t *bytes, size_t len);
/* `lanecast lookup`: 0, or the reader's status for an invalid point. */
int reader_lookup(real_t mu, real_t sigma, real_t d, real_t *p, unsigned *clamped);
/* `lanecast prob` with one lane: q = ego_speed, speed, mu_t, sigma,
 * critical_gap, lane_change_time, distance. */
int reader_prob(const real_t q[7], real_t *p);

#endif
