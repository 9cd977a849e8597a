/* The queries of examples/query_cost.rs through the C evaluator, for
 * instruction counting with valgrind --tool=callgrind:
 *   cost TABLE.lct N     (cost per query = (Ir(N) - Ir(0)) / N)
 */
#include "lanecast.h"

#include <stdio.h>
#include <stdlib.h>

static uint64_t state = 2021;

static double next(void) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(state >> 11) / 9007199254740992.0;
}

int main(int argc, char **argv) {
    FILE *f;
    long len;
    uint8_t *b;
    lct_table t;
    long n, i;
    double sum = 0.0;
    int st;
    if (argc != 3) { fprintf(stderr, "usage: cost TABLE.lct N\n"); return 2; }
    f = fopen(argv[1], "rb");
    if (!f) { fprintf(stderr, "cannot open %s\n", argv[1]); return 1; }
    fseek(f, 0, SEEK_END);
    len = ftell(f);
    fseek(f, 0, SEEK_SET);
    b = malloc((size_t)len);
    if (!b || fread(b, 1, (size_t)len, f) != (size_t)len) { fprintf(stderr, "cannot read\n"); return 1; }
    fclose(f);
    st = lct_parse(b, (size_t)len, &t);
    if (st != LCT_OK) { fprintf(stderr, "%s\n", lct_status_string(st)); return 1; }
    n = atol(argv[2]);
    for (i = 0; i < n; i++) {
        lct_lane lane;
        double ego, p, d;
        unsigned clamped;
        ego = 10.0 + 25.0 * next();
        lane.speed = 10.0 + 25.0 * next();
        lane.mu_t = 0.5 + next();
        lane.sigma = 0.2 + 0.8 * next();
        lane.critical_gap = 1.6 * lane.speed + 1.0;
        lane.lane_change_time = 3.0;
        d = 3000.0 * next();
        if (lct_two_lane(&t, ego, &lane, d, &p, &clamped) != LCT_OK) p = -1.0;
        sum += p;
    }
    printf("%ld queries, sum %.12f\n", n, sum);
    free(b);
    return 0;
}
