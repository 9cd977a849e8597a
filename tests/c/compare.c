/* Test driver for c/lanecast.c (built by tests/c_reader.rs).
 *
 *   compare TABLE.lct < queries    one line "ego v2 mu_t sigma g t distance"
 *                                  per query; prints "status p clamped"
 *   compare --header < queries     the same on the table compiled in from
 *                                  the header named by -DLCT_HEADER
 *   compare --check FILE...        prints the lct_parse status of each file
 *   compare --lookup TABLE.lct SCHEME < points
 *                                  one line "mu sigma d" per point; prints
 *                                  "status p clamped" (lct_lookup)
 */
#include "lanecast.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef LCT_HEADER
#include LCT_HEADER
#endif

static uint8_t *slurp(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    uint8_t *buf;
    long n;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = malloc(n > 0 ? (size_t)n : 1);
    if (buf && n > 0 && fread(buf, 1, (size_t)n, f) != (size_t)n) { free(buf); buf = NULL; }
    fclose(f);
    *len = (size_t)(n > 0 ? n : 0);
    return buf;
}

/* Inputs are read as double and rounded to lct_real (float under
 * -DLCT_EVAL_F32), as the Rust side does with `as f32`; the answer is
 * printed as the exact double of the lct_real. */
static int run_queries(const lct_table *t) {
    double ego, v2, mu_t, sigma, g, lc, dist;
    while (scanf("%lf %lf %lf %lf %lf %lf %lf", &ego, &v2, &mu_t, &sigma, &g, &lc, &dist) == 7) {
        lct_lane lane;
        lct_real p;
        unsigned clamped;
        int st;
        lane.speed = (lct_real)v2; lane.mu_t = (lct_real)mu_t; lane.sigma = (lct_real)sigma;
        lane.critical_gap = (lct_real)g; lane.lane_change_time = (lct_real)lc;
        st = lct_two_lane(t, (lct_real)ego, &lane, (lct_real)dist, &p, &clamped);
        printf("%d %.17g %u\n", st, (double)p, clamped);
    }
    return 0;
}

static int run_lookups(const lct_table *t, int scheme) {
    double mu, sigma, d;
    lct_real p;
    unsigned clamped;
    while (scanf("%lf %lf %lf", &mu, &sigma, &d) == 3) {
        int st = lct_lookup(t, scheme, (lct_real)mu, (lct_real)sigma, (lct_real)d, &p, &clamped);
        printf("%d %.17g %u\n", st, (double)p, clamped);
    }
    return 0;
}

int main(int argc, char **argv) {
    lct_table t;
    int st;
    if (argc == 4 && strcmp(argv[1], "--lookup") == 0) {
        size_t len = 0;
        uint8_t *b = slurp(argv[2], &len);
        if (!b) { fprintf(stderr, "cannot read %s\n", argv[2]); return 1; }
        st = lct_parse(b, len, &t);
        if (st != LCT_OK) { fprintf(stderr, "%s: %s\n", argv[2], lct_status_string(st)); return 1; }
        st = run_lookups(&t, atoi(argv[3]));
        free(b);
        return st;
    }
    if (argc >= 2 && strcmp(argv[1], "--check") == 0) {
        int i;
        for (i = 2; i < argc; i++) {
            size_t len = 0;
            uint8_t *b = slurp(argv[i], &len);
            if (!b) { printf("%s io\n", argv[i]); continue; }
            st = lct_parse(b, len, &t);
            printf("%s %d\n", argv[i], st);
            free(b);
        }
        return 0;
    }
    if (argc == 2 && strcmp(argv[1], "--header") == 0) {
#ifdef LCT_HEADER
        st = lct_table_from_arrays(&t, LCT_HEADER_NAME(AXES), LCT_HEADER_ENCODING, LCT_HEADER_SAMPLES,
                                   LCT_HEADER_NAME(payload), sizeof LCT_HEADER_NAME(payload));
        if (st != LCT_OK) { fprintf(stderr, "header table: %s\n", lct_status_string(st)); return 1; }
        return run_queries(&t);
#else
        fprintf(stderr, "built without -DLCT_HEADER\n");
        return 2;
#endif
    }
    if (argc == 2) {
        size_t len = 0;
        uint8_t *b = slurp(argv[1], &len);
        if (!b) { fprintf(stderr, "cannot read %s\n", argv[1]); return 1; }
        st = lct_parse(b, len, &t);
        if (st != LCT_OK) { fprintf(stderr, "%s: %s\n", argv[1], lct_status_string(st)); return 1; }
        st = run_queries(&t);
        free(b);
        return st;
    }
    fprintf(stderr, "usage: compare TABLE.lct | --header | --check FILE...\n");
    return 2;
}
