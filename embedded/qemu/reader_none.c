/* No reader: the harness alone, whose size is subtracted from a reader
 * build's to give the reader's flash and static RAM. */
#include "reader.h"

int reader_open(const uint8_t *bytes, size_t len) { return bytes == 0 || len == 0; }

int reader_lookup(real_t mu, real_t sigma, real_t d, real_t *p, unsigned *clamped) {
    (void)sigma;
    (void)d;
    *p = mu;
    *clamped = 0;
    return 0;
}

int reader_prob(const real_t q[7], real_t *p) {
    *p = q[0];
    return 0;
}
