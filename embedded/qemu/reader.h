/* What the harness asks of a reader: one table, validated once, then point
 * lookups (default cubic scheme) and one-lane-change evaluations. One
 * adapter per reader: reader_c.c (c/lanecast.c), reader_rust.c (the no_std
 * crate in embedded/), reader_none.c (nothing: the size baseline). */
#ifndef LANECAST_QEMU_READER_H
#define LANECAST_QEMU_READER_H

#include <stddef.h>
#include <stdint.h>

/* 0 when the `len` bytes are a valid table, which stays in use. */
int reader_open(const uint8_t *bytes, size_t len);
/* `lanecast lookup`: 0, or the reader's status for an invalid point. */
int reader_lookup(double mu, double sigma, double d, double *p, unsigned *clamped);
/* `lanecast prob` with one lane: q = ego_speed, speed, mu_t, sigma,
 * critical_gap, lane_change_time, distance. */
int reader_prob(const double q[7], double *p);

#endif
