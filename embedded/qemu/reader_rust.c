/* The Rust no_std reader (embedded/, liblanecast_embedded_example.a) behind
 * the harness's interface: lanecast_* in f64, lanecast_*_f32 with
 * -DREADER_F32. */
#include "reader.h"

#ifdef READER_F32
#define OPEN lanecast_open_f32
#define LOOKUP lanecast_lookup_f32
#define PROB lanecast_prob_one_f32
#else
#define OPEN lanecast_open
#define LOOKUP lanecast_lookup
#define PROB lanecast_prob_one
#endif

int OPEN(const uint8_t *bytes, size_t len);
int LOOKUP(real_t mu, real_t sigma, real_t d, real_t *p, uint32_t *clamped);
int PROB(real_t ego, real_t v2, real_t mu_t, real_t sigma, real_t gap, real_t t, real_t distance,
         real_t *p);

int reader_open(const uint8_t *bytes, size_t len) { return OPEN(bytes, len); }

int reader_lookup(real_t mu, real_t sigma, real_t d, real_t *p, unsigned *clamped) {
    uint32_t c = 0;
    int st = LOOKUP(mu, sigma, d, p, &c);
    *clamped = c;
    return st;
}

int reader_prob(const real_t q[7], real_t *p) { return PROB(q[0], q[1], q[2], q[3], q[4], q[5], q[6], p); }
