/* The C reader (c/lanecast.c) behind the harness's interface; built with
 * -DREADER_F32 -DLCT_EVAL_F32 for the float evaluator. */
#include "lanecast.h"
#include "reader.h"

static lct_table table;

int reader_open(const uint8_t *bytes, size_t len) { return lct_parse(bytes, len, &table); }

int reader_lookup(real_t mu, real_t sigma, real_t d, real_t *p, unsigned *clamped) {
    return lct_lookup(&table, LCT_CUBIC, mu, sigma, d, p, clamped);
}

int reader_prob(const real_t q[7], real_t *p) {
    lct_lane lane;
    unsigned clamped;
    lane.speed = q[1];
    lane.mu_t = q[2];
    lane.sigma = q[3];
    lane.critical_gap = q[4];
    lane.lane_change_time = q[5];
    return lct_two_lane(&table, q[0], &lane, q[6], p, &clamped);
}
