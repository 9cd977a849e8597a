/* The Rust no_std reader (embedded/, liblanecast_embedded_example.a) behind
 * the harness's interface. */
#include "reader.h"

int lanecast_open(const uint8_t *bytes, size_t len);
int lanecast_lookup(double mu, double sigma, double d, double *p, uint32_t *clamped);
int lanecast_prob_one(double ego, double v2, double mu_t, double sigma, double gap, double t,
                      double distance, double *p);

int reader_open(const uint8_t *bytes, size_t len) { return lanecast_open(bytes, len); }

int reader_lookup(double mu, double sigma, double d, double *p, unsigned *clamped) {
    uint32_t c = 0;
    int st = lanecast_lookup(mu, sigma, d, p, &c);
    *clamped = c;
    return st;
}

int reader_prob(const double q[7], double *p) {
    return lanecast_prob_one(q[0], q[1], q[2], q[3], q[4], q[5], q[6], p);
}
