/* lanecast.c — see lanecast.h. C99. */
#include "lanecast.h"

#include <string.h>

#define LCT_HEADER_LEN 168u
#define LCT_PAYLOAD_ALIGN 16u
#define LCT_MAX_PROVENANCE (1ull << 20)
#define LCT_MAX_ENTRIES (1ull << 31)
#define LCT_MAX_AXIS_COUNT (1u << 16)

static uint32_t rd_u32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint64_t rd_u64(const uint8_t *p) {
    return (uint64_t)rd_u32(p) | ((uint64_t)rd_u32(p + 4) << 32);
}

static double rd_f64(const uint8_t *p) {
    uint64_t b = rd_u64(p);
    double x;
    memcpy(&x, &b, sizeof x);
    return x;
}

static uint64_t f64_bits(double x) {
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

static double f64_from(uint64_t b) {
    double x;
    memcpy(&x, &b, sizeof x);
    return x;
}

/* Natural logarithm: fdlibm's __ieee754_log (Sun Microsystems, 1993), the
 * very operations of math::ln_f64 in the Rust crate, so that this reader
 * answers bit for bit what the Rust one does on any IEEE-754 machine (a
 * libm's log differs from it, and from other libms, by an ulp here and
 * there). Needs -ffp-contract=off: a fused multiply-add changes the bits. */
double lct_log(double x) {
    const double ln2_hi = f64_from(0x3fe62e42fee00000ull);
    const double ln2_lo = f64_from(0x3dea39ef35793c76ull);
    const double lg1 = f64_from(0x3fe5555555555593ull);
    const double lg2 = f64_from(0x3fd999999997fa04ull);
    const double lg3 = f64_from(0x3fd2492494229359ull);
    const double lg4 = f64_from(0x3fcc71c51d8e78afull);
    const double lg5 = f64_from(0x3fc7466496cb03deull);
    const double lg6 = f64_from(0x3fc39a09d078c69full);
    const double lg7 = f64_from(0x3fc2f112df3e5244ull);
    uint64_t bits, m_bits;
    int64_t k = 0;
    double f, hfsq, s, z, w, t1, t2, r, dk;
    if (x != x || x < 0.0) return f64_from(0x7ff8000000000000ull); /* NaN */
    if (x == 0.0) return -f64_from(0x7ff0000000000000ull);       /* -inf */
    bits = f64_bits(x);
    if (bits == 0x7ff0000000000000ull) return x;                 /* +inf */
    if ((bits >> 52) == 0) {
        /* subnormal: scale into the normal range */
        bits = f64_bits(x * 18014398509481984.0); /* 2^54 */
        k = -54;
    }
    k += (int64_t)(bits >> 52) - 1023;
    /* m in [sqrt(1/2), sqrt(2)) */
    m_bits = (bits & 0x000fffffffffffffull) | 0x3ff0000000000000ull;
    if (m_bits > 0x3ff6a09e667f3bcdull) {
        m_bits -= 1ull << 52;
        k += 1;
    }
    f = f64_from(m_bits) - 1.0;
    hfsq = 0.5 * f * f;
    s = f / (2.0 + f);
    z = s * s;
    w = z * z;
    t1 = w * (lg2 + w * (lg4 + w * lg6));
    t2 = z * (lg1 + w * (lg3 + w * (lg5 + w * lg7)));
    r = t2 + t1;
    dk = (double)k;
    return dk * ln2_hi - ((hfsq - (s * (hfsq + r) + dk * ln2_lo)) - f);
}

static uint32_t f32_bits(float x) {
    uint32_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

static float f32_from(uint32_t b) {
    float x;
    memcpy(&x, &b, sizeof x);
    return x;
}

/* math::ln for positive normal x: the same bit split and Horner polynomial
 * in float operations. */
static float logf_normal(float x) {
    const float ln2 = 0.693147182f; /* core::f32::consts::LN_2 */
    uint32_t bits = f32_bits(x), m_bits;
    int32_t e = (int32_t)((bits >> 23) & 0xffu) - 127;
    float f, q;
    m_bits = (bits & 0x007fffffu) | 0x3f800000u;
    if (m_bits > 0x3fb504f3u) {
        m_bits -= 0x00800000u;
        e += 1;
    }
    f = f32_from(m_bits) - 1.0f;
    q = 1.0f + f * (-0.49999988f + f * (0.33333325f + f * (-0.25001585f + f * (0.20002072f
        + f * (-0.16609126f + f * (0.14180079f + f * (-0.13240843f + f * (0.1291417f
        + f * -0.07638592f))))))));
    return f * q + (float)e * ln2;
}

/* Natural logarithm in float: math::ln32 of the Rust crate (the
 * single-precision evaluator's), bit for bit on any IEEE-754 machine. */
float lct_logf(float x) {
    if (x != x || x < 0.0f) return f32_from(0x7fc00000u);
    if (x == 0.0f) return -f32_from(0x7f800000u);
    if (f32_bits(x) == 0x7f800000u) return x;
    if (x < 1.17549435e-38f) return logf_normal(x * 16777216.0f) - 24.0f * 0.693147182f;
    return logf_normal(x);
}

/* CRC-32 (IEEE 802.3, reflected, as zlib and crc32fast). */
static uint32_t crc32(const uint8_t *p, size_t n) {
    uint32_t c = 0xffffffffu;
    size_t i;
    int k;
    for (i = 0; i < n; i++) {
        c ^= p[i];
        for (k = 0; k < 8; k++) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c ^ 0xffffffffu;
}

static int utf8_valid(const uint8_t *p, size_t n) {
    size_t i = 0;
    while (i < n) {
        uint8_t c = p[i];
        size_t len;
        uint32_t cp, min;
        size_t k;
        if (c < 0x80) { i++; continue; }
        if ((c & 0xe0) == 0xc0) { len = 2; cp = c & 0x1f; min = 0x80; }
        else if ((c & 0xf0) == 0xe0) { len = 3; cp = c & 0x0f; min = 0x800; }
        else if ((c & 0xf8) == 0xf0) { len = 4; cp = c & 0x07; min = 0x10000; }
        else return 0;
        if (n - i < len) return 0;
        for (k = 1; k < len; k++) {
            if ((p[i + k] & 0xc0) != 0x80) return 0;
            cp = (cp << 6) | (p[i + k] & 0x3f);
        }
        if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return 0;
        i += len;
    }
    return 1;
}

static int finite(double x) { return x == x && x - x == 0.0; }

static double axis_last(const lct_axis *a) { return a->start + (double)(a->count - 1) * a->step; }

/* src/grid.rs: Axis::validate. kind: 0 mu, 1 sigma, 2 d. */
static int axis_valid(const lct_axis *a, int kind) {
    double lo, hi;
    if (a->count == 0 || a->count > LCT_MAX_AXIS_COUNT) return 0;
    if (!finite(a->start) || !finite(a->step) || !(a->step > 0.0)) return 0;
    lo = a->start;
    hi = axis_last(a);
    if (!finite(hi)) return 0;
    if (kind == 0 && (lo < -30.0 || hi > 30.0)) return 0;
    if (kind == 1 && (lo < 0.0 || hi > 5.0)) return 0;
    if (kind == 2 && (lo < 0.0 || hi > 1.0 + 1e-12)) return 0;
    return 1;
}

static size_t entry_size(uint32_t e) {
    switch (e) {
    case LCT_UNORM8: return 1;
    case LCT_F16: case LCT_UNORM16: return 2;
    case LCT_F32: case LCT_COUNTS: return 4;
    default: return 0;
    }
}

/* An IEEE half as a double, exactly, from its bits (no libm). */
static double half_to_double(uint16_t h) {
    uint64_t sign = (uint64_t)(h & 0x8000) << 48;
    uint64_t e = (h >> 10) & 0x1f, m = h & 0x3ff;
    if (e == 0) {
        /* zero or subnormal: m * 2^-24, exact */
        double v = (double)m * 5.9604644775390625e-08;
        return (h & 0x8000) ? -v : v;
    }
    if (e == 31) return f64_from(sign | 0x7ff0000000000000ull | (m << 42)); /* inf, NaN */
    return f64_from(sign | ((e - 15 + 1023) << 52) | (m << 42));
}

double lct_entry(const lct_table *t, size_t i) {
    const uint8_t *p = t->payload;
    switch (t->encoding) {
    case LCT_UNORM16: return (double)(uint16_t)(p[2 * i] | (p[2 * i + 1] << 8)) * (1.0 / 65535.0);
    case LCT_UNORM8: return (double)p[i] / 255.0;
    case LCT_F16: return half_to_double((uint16_t)(p[2 * i] | (p[2 * i + 1] << 8)));
    case LCT_F32: {
        uint32_t b = rd_u32(p + 4 * i);
        float f;
        memcpy(&f, &b, sizeof f);
        return (double)f;
    }
    default: return (double)rd_u32(p + 4 * i) * (1.0 / (double)t->path_count);
    }
}

static int check_values(const lct_table *t) {
    uint64_t n = (uint64_t)t->mu.count * t->sigma.count * t->d.count, i;
    for (i = 0; i < n; i++) {
        if (t->encoding == LCT_COUNTS) {
            if ((uint64_t)rd_u32(t->payload + 4 * i) > t->path_count) return LCT_ERR_VALUE;
        } else {
            double v = lct_entry(t, (size_t)i);
            if (!(v >= 0.0 && v <= 1.0)) return LCT_ERR_VALUE;
        }
    }
    return LCT_OK;
}

int lct_parse(const uint8_t *b, size_t len, lct_table *out) {
    static const uint8_t magic[8] = {'L', 'A', 'N', 'E', 'C', 'A', 'S', 'T'};
    uint64_t prov_off, prov_len, pay_off, pay_len, path_start, path_end, entries, end, expect_off;
    size_t i;
    if (len < 8) return memcmp(b, magic, len) == 0 ? LCT_ERR_TRUNCATED : LCT_ERR_MAGIC;
    if (memcmp(b, magic, 8) != 0) return LCT_ERR_MAGIC;
    if (len < 12) return LCT_ERR_TRUNCATED;
    if (rd_u32(b + 8) != 1) return LCT_ERR_VERSION;
    if (len < LCT_HEADER_LEN) return LCT_ERR_TRUNCATED;
    if (rd_u32(b + 164) != crc32(b, 164)) return LCT_ERR_CRC;
    if (rd_u32(b + 12) != LCT_HEADER_LEN) return LCT_ERR_INCONSISTENT;
    if (rd_u32(b + 116) != 0 || rd_u32(b + 160) != 0) return LCT_ERR_INCONSISTENT;
    out->mu.start = rd_f64(b + 16); out->mu.step = rd_f64(b + 24); out->mu.count = rd_u32(b + 64);
    out->sigma.start = rd_f64(b + 32); out->sigma.step = rd_f64(b + 40); out->sigma.count = rd_u32(b + 68);
    out->d.start = rd_f64(b + 48); out->d.step = rd_f64(b + 56); out->d.count = rd_u32(b + 72);
    if (!axis_valid(&out->mu, 0) || !axis_valid(&out->sigma, 1) || !axis_valid(&out->d, 2))
        return LCT_ERR_INCONSISTENT;
    out->encoding = rd_u32(b + 76);
    if (entry_size(out->encoding) == 0) return LCT_ERR_INCONSISTENT;
    out->samples_per_cell = rd_u64(b + 80);
    path_start = rd_u64(b + 88);
    path_end = rd_u64(b + 96);
    if (rd_u32(b + 112) != 1) return LCT_ERR_INCONSISTENT; /* RNG id */
    prov_off = rd_u64(b + 120); prov_len = rd_u64(b + 128);
    pay_off = rd_u64(b + 136); pay_len = rd_u64(b + 144);
    if (path_start >= path_end || path_end > out->samples_per_cell) return LCT_ERR_INCONSISTENT;
    if (out->samples_per_cell > 0xffffffffull) return LCT_ERR_INCONSISTENT;
    if (out->encoding != LCT_COUNTS && !(path_start == 0 && path_end == out->samples_per_cell))
        return LCT_ERR_INCONSISTENT;
    if (prov_off != LCT_HEADER_LEN || prov_len > LCT_MAX_PROVENANCE) return LCT_ERR_INCONSISTENT;
    expect_off = (LCT_HEADER_LEN + prov_len + LCT_PAYLOAD_ALIGN - 1) / LCT_PAYLOAD_ALIGN * LCT_PAYLOAD_ALIGN;
    if (pay_off != expect_off) return LCT_ERR_INCONSISTENT;
    entries = (uint64_t)out->mu.count * out->sigma.count * out->d.count;
    if (entries > LCT_MAX_ENTRIES) return LCT_ERR_INCONSISTENT;
    if (pay_len != entries * entry_size(out->encoding)) return LCT_ERR_INCONSISTENT;
    end = pay_off + pay_len;
    if ((uint64_t)len < end) return LCT_ERR_TRUNCATED;
    if ((uint64_t)len > end) return LCT_ERR_INCONSISTENT;
    if (crc32(b + prov_off, (size_t)prov_len) != rd_u32(b + 152)) return LCT_ERR_CRC;
    if (crc32(b + pay_off, (size_t)pay_len) != rd_u32(b + 156)) return LCT_ERR_CRC;
    for (i = (size_t)(prov_off + prov_len); i < (size_t)pay_off; i++)
        if (b[i] != 0) return LCT_ERR_INCONSISTENT;
    if (!utf8_valid(b + prov_off, (size_t)prov_len)) return LCT_ERR_INCONSISTENT;
    out->path_count = path_end - path_start;
    out->payload = b + pay_off;
    return check_values(out);
}

int lct_table_from_arrays(lct_table *out, const double axes[9], uint32_t encoding,
                          uint64_t samples_per_cell, const uint8_t *payload, size_t payload_len) {
    uint64_t entries;
    lct_axis *ax[3];
    int k;
    ax[0] = &out->mu; ax[1] = &out->sigma; ax[2] = &out->d;
    for (k = 0; k < 3; k++) {
        double c = axes[3 * k + 2];
        ax[k]->start = axes[3 * k];
        ax[k]->step = axes[3 * k + 1];
        /* c in [1, 2^16] and whole (the conversion truncates, exactly there) */
        if (!(c >= 1.0 && c <= (double)LCT_MAX_AXIS_COUNT) || c != (double)(uint32_t)c)
            return LCT_ERR_INCONSISTENT;
        ax[k]->count = (uint32_t)c;
        if (!axis_valid(ax[k], k)) return LCT_ERR_INCONSISTENT;
    }
    if (entry_size(encoding) == 0 || encoding == LCT_COUNTS) return LCT_ERR_INCONSISTENT;
    if (samples_per_cell == 0 || samples_per_cell > 0xffffffffull) return LCT_ERR_INCONSISTENT;
    entries = (uint64_t)out->mu.count * out->sigma.count * out->d.count;
    if (entries > LCT_MAX_ENTRIES) return LCT_ERR_INCONSISTENT;
    if ((uint64_t)payload_len != entries * entry_size(encoding))
        return (uint64_t)payload_len < entries * entry_size(encoding) ? LCT_ERR_TRUNCATED
                                                                     : LCT_ERR_INCONSISTENT;
    out->encoding = encoding;
    out->samples_per_cell = samples_per_cell;
    out->path_count = samples_per_cell;
    out->payload = payload;
    return check_values(out);
}

/* ---- the evaluator's arithmetic: double, or float with -DLCT_EVAL_F32 ---- */

#ifdef LCT_EVAL_F32
#define LCT_K(x) ((float)(x##f))
#define LCT_LOG lct_logf
static float half_to_real(uint16_t h) {
    uint32_t sign = (uint32_t)(h & 0x8000) << 16, e = (h >> 10) & 0x1f, m = h & 0x3ff, b;
    float f;
    if (e == 0) {
        /* zero or subnormal: m * 2^-24, exact in float */
        f = (float)m * 5.9604644775390625e-08f;
        return (h & 0x8000) ? -f : f;
    }
    b = e == 31 ? (sign | 0x7f800000u | (m << 13)) : (sign | ((e - 15 + 127) << 23) | (m << 13));
    memcpy(&f, &b, sizeof f);
    return f;
}
static float abs_r(float x) {
    uint32_t b;
    memcpy(&b, &x, sizeof b);
    b &= 0x7fffffffu;
    memcpy(&x, &b, sizeof x);
    return x;
}
#else
#define LCT_K(x) (x)
#define LCT_LOG lct_log
static double half_to_real(uint16_t h) { return half_to_double(h); }
static double abs_r(double x) { return f64_from(f64_bits(x) & 0x7fffffffffffffffull); }
#endif

static int finite_r(lct_real x) { return x == x && x - x == LCT_K(0.0); }

/* ---- interpolation: src/interp.rs ---- */

typedef struct {
    lct_real start, inv_step, last;
    uint32_t count;
} fast_axis;

static fast_axis fast(const lct_axis *a) {
    fast_axis f;
    f.start = (lct_real)a->start;
    f.inv_step = LCT_K(1.0) / (lct_real)a->step;
    f.last = (lct_real)(a->count - 1);
    f.count = a->count;
    return f;
}

/* Lower index, weight of the upper neighbour; returns whether clamped. */
static int locate(const fast_axis *a, lct_real x, uint32_t *i, lct_real *w) {
    lct_real t;
    if (a->count == 1) { *i = 0; *w = LCT_K(0.0); return x != a->start; }
    t = (x - a->start) * a->inv_step;
    if (t <= LCT_K(0.0)) { *i = 0; *w = LCT_K(0.0); return t < LCT_K(0.0); }
    if (t >= a->last) { *i = a->count - 2; *w = LCT_K(1.0); return t > a->last; }
    *i = (uint32_t)t;
    *w = t - (lct_real)*i;
    return 0;
}

static uint32_t upper(const fast_axis *a, uint32_t i) { return a->count > 1 ? i + 1 : i; }

typedef struct {
    const lct_table *t;
    fast_axis mu, sigma, d;
    size_t stride_mu, stride_sigma;
    uint32_t is, is1;
    lct_real ws;
    int clamped_sigma;
    int scheme; /* enum lct_scheme */
    lct_real scale; /* 1 / paths, for the counts encoding */
} slice;

/* The entry at row-major index i as a probability in lct_real (for double,
 * lct_entry's very operations). */
static lct_real entry_r(const slice *s, size_t i) {
    const uint8_t *p = s->t->payload;
    switch (s->t->encoding) {
    case LCT_UNORM16:
        return (lct_real)(uint16_t)(p[2 * i] | (p[2 * i + 1] << 8)) * (LCT_K(1.0) / LCT_K(65535.0));
    case LCT_UNORM8: return (lct_real)p[i] / LCT_K(255.0);
    case LCT_F16: return half_to_real((uint16_t)(p[2 * i] | (p[2 * i + 1] << 8)));
    case LCT_F32: {
        uint32_t b = rd_u32(p + 4 * i);
        float f;
        memcpy(&f, &b, sizeof f);
        return (lct_real)f;
    }
    default: return (lct_real)rd_u32(p + 4 * i) * s->scale;
    }
}

/* interp::limited_cubic: the same operations in the same order. */
static lct_real limited_cubic(lct_real y0, lct_real y1, lct_real y2, lct_real y3, lct_real t) {
    lct_real secant = y2 - y1, m1 = LCT_K(0.5) * (y2 - y0), m2 = LCT_K(0.5) * (y3 - y1), limit, s;
    lct_real h00, h01, h10, h11;
    if ((y1 - y0) * secant <= LCT_K(0.0)) m1 = LCT_K(0.0);
    if ((y3 - y2) * secant <= LCT_K(0.0)) m2 = LCT_K(0.0);
    limit = LCT_K(3.0) * secant;
    if (secant > LCT_K(0.0)) {
        if (limit < m1) m1 = limit;
        if (limit < m2) m2 = limit;
    } else {
        if (limit > m1) m1 = limit;
        if (limit > m2) m2 = limit;
    }
    s = LCT_K(1.0) - t;
    h00 = (LCT_K(1.0) + LCT_K(2.0) * t) * s * s;
    h01 = t * t * (LCT_K(3.0) - LCT_K(2.0) * t);
    h10 = t * s * s;
    h11 = t * t * (t - LCT_K(1.0));
    return h00 * y1 + h01 * y2 + h10 * m1 + h11 * m2;
}

/* The table at mu index im, d row j, limited cubic along sigma. */
static lct_real column(const slice *s, uint32_t im, uint32_t j) {
    size_t step = s->stride_sigma;
    size_t base = (size_t)im * s->stride_mu + (size_t)s->is * step + j;
    lct_real y0, y1 = entry_r(s, base), y2, y3;
    if (s->is1 == s->is) return y1;
    y2 = entry_r(s, base + step);
    y0 = s->is > 0 ? entry_r(s, base - step) : LCT_K(2.0) * y1 - y2;
    y3 = s->is1 + 1 < s->sigma.count ? entry_r(s, base + 2 * step) : LCT_K(2.0) * y2 - y1;
    return limited_cubic(y0, y1, y2, y3, s->ws);
}

static lct_real row_cubic(const slice *s, uint32_t im, lct_real w, uint32_t j) {
    uint32_t im1 = im + (s->mu.count > 1 ? 1 : 0);
    lct_real c0, c1 = column(s, im, j), c2, c3;
    if (im1 == im) return c1;
    c2 = column(s, im1, j);
    c0 = im > 0 ? column(s, im - 1, j) : LCT_K(2.0) * c1 - c2;
    c3 = im1 + 1 < s->mu.count ? column(s, im1 + 1, j) : LCT_K(2.0) * c2 - c1;
    return limited_cubic(c0, c1, c2, c3, w);
}

static lct_real ln_d(const slice *s, uint32_t j) {
    return LCT_LOG((lct_real)s->t->d.start + (lct_real)j * (lct_real)s->t->d.step);
}

static lct_real row_linear(const slice *s, uint32_t im, lct_real w, uint32_t j) {
    size_t base = (size_t)im * s->stride_mu + (size_t)s->is * s->stride_sigma + j;
    size_t ds = (size_t)(s->is1 - s->is) * s->stride_sigma;
    size_t dm = (size_t)(upper(&s->mu, im) - im) * s->stride_mu;
    lct_real a = entry_r(s, base), b = entry_r(s, base + dm);
    lct_real a0 = a + (entry_r(s, base + ds) - a) * s->ws;
    lct_real a1 = b + (entry_r(s, base + dm + ds) - b) * s->ws;
    return a0 + (a1 - a0) * w;
}

static lct_real row_at(const slice *s, uint32_t im, lct_real w, uint32_t j) {
    return s->scheme == LCT_TRILINEAR ? row_linear(s, im, w, j) : row_cubic(s, im, w, j);
}

static lct_real row_along(const slice *s, lct_real u, uint32_t j, int *clamped) {
    lct_real l = ln_d(s, j), mu, w;
    uint32_t im;
    mu = finite_r(l) ? u + l : u + ln_d(s, upper(&s->d, j));
    *clamped = locate(&s->mu, mu, &im, &w);
    return row_at(s, im, w, j);
}

/* Interpolator::lookup_along. */
static lct_real lookup_along(const slice *s, lct_real u, lct_real d, unsigned *clamped) {
    uint32_t id;
    lct_real wd, lo, hi, p;
    int cd = locate(&s->d, d, &id, &wd), ca, cb, cm;
    lo = row_along(s, u, id, &ca);
    hi = row_along(s, u, upper(&s->d, id), &cb);
    p = lo + (hi - lo) * wd;
    if (p < LCT_K(0.0)) p = LCT_K(0.0);
    if (p > LCT_K(1.0)) p = LCT_K(1.0);
    cm = ca || cb;
    if (!cm && !finite_r(ln_d(s, id)) && d > LCT_K(0.0)) {
        lct_real x = u + LCT_LOG(d);
        cm = x < s->mu.start || x > s->mu.start + s->mu.last / s->mu.inv_step;
    }
    if (cm) *clamped |= LCT_CLAMPED_MU;
    if (s->clamped_sigma) *clamped |= LCT_CLAMPED_SIGMA;
    if (cd) *clamped |= LCT_CLAMPED_D;
    return p;
}

/* Interpolator::lookup_slice: at fixed mu, rows by the slice's scheme. */
static lct_real lookup_slice(const slice *s, lct_real mu, lct_real d, unsigned *clamped) {
    uint32_t im, id;
    lct_real wm, wd, lo, hi, p;
    int cm = locate(&s->mu, mu, &im, &wm), cd = locate(&s->d, d, &id, &wd);
    lo = row_at(s, im, wm, id);
    hi = row_at(s, im, wm, upper(&s->d, id));
    p = lo + (hi - lo) * wd;
    if (p < LCT_K(0.0)) p = LCT_K(0.0);
    if (p > LCT_K(1.0)) p = LCT_K(1.0);
    if (cm) *clamped |= LCT_CLAMPED_MU;
    if (s->clamped_sigma) *clamped |= LCT_CLAMPED_SIGMA;
    if (cd) *clamped |= LCT_CLAMPED_D;
    return p;
}

static void init_slice(slice *s, const lct_table *t, int scheme, lct_real sigma) {
    s->t = t;
    s->mu = fast(&t->mu);
    s->sigma = fast(&t->sigma);
    s->d = fast(&t->d);
    s->stride_mu = (size_t)t->sigma.count * t->d.count;
    s->stride_sigma = t->d.count;
    s->scheme = scheme;
    s->scale = t->encoding == LCT_COUNTS ? (lct_real)(1.0 / (double)t->path_count) : LCT_K(1.0);
    s->clamped_sigma = locate(&s->sigma, sigma, &s->is, &s->ws);
    s->is1 = upper(&s->sigma, s->is);
}

/* Interpolator::point. */
int lct_lookup(const lct_table *t, int scheme, lct_real mu, lct_real sigma, lct_real d,
               lct_real *probability, unsigned *clamped) {
    slice s;
    lct_real lo, hi, dc, p;
    unsigned ignored = 0;
    uint32_t im;
    lct_real wm;
    *probability = LCT_K(0.0);
    *clamped = 0;
    if (!finite_r(mu) || !finite_r(sigma) || !finite_r(d) || sigma < LCT_K(0.0) || d < LCT_K(0.0) || d > LCT_K(1.0))
        return LCT_ERR_INPUT;
    if (scheme != LCT_CUBIC && scheme != LCT_TRILINEAR) return LCT_ERR_INPUT;
    init_slice(&s, t, scheme, sigma);
    if (scheme == LCT_TRILINEAR) {
        *probability = lookup_slice(&s, mu, d, clamped);
        return LCT_OK;
    }
    lo = s.d.start;
    hi = s.d.start + s.d.last / s.d.inv_step;
    dc = d < lo ? lo : (d > hi ? hi : d);
    if (dc <= LCT_K(0.0)) {
        *probability = lookup_slice(&s, mu, d, clamped);
        return LCT_OK;
    }
    p = lookup_along(&s, mu - LCT_LOG(dc), dc, &ignored);
    if (s.is == 0 && s.is1 == 1 && s.sigma.start == LCT_K(0.0)) {
        slice zero = s, next = s;
        lct_real at_zero, above;
        zero.is = 0; zero.is1 = 0; zero.ws = LCT_K(0.0); zero.clamped_sigma = 0;
        zero.scheme = LCT_TRILINEAR;
        next.is = 1; next.is1 = 1; next.ws = LCT_K(0.0); next.clamped_sigma = 0;
        at_zero = lookup_slice(&zero, mu, dc, &ignored);
        above = lookup_along(&next, mu - LCT_LOG(dc), dc, &ignored);
        p = at_zero + (above - at_zero) * s.ws;
    }
    *probability = p;
    if (locate(&s.mu, mu, &im, &wm)) *clamped |= LCT_CLAMPED_MU;
    if (s.clamped_sigma) *clamped |= LCT_CLAMPED_SIGMA;
    if (dc != d) *clamped |= LCT_CLAMPED_D;
    return LCT_OK;
}

/* ---- physical -> normalised: src/model/normalise.rs ---- */

static int speed_ok(lct_real v) { return finite_r(v) && v > LCT_K(0.0); }

int lct_two_lane(const lct_table *t, lct_real ego_speed, const lct_lane *lane, lct_real distance,
                 lct_real *probability, unsigned *clamped) {
    return lct_two_lane_scheme(t, LCT_CUBIC, ego_speed, lane, distance, probability, clamped);
}

int lct_two_lane_scheme(const lct_table *t, int scheme, lct_real ego_speed, const lct_lane *lane,
                        lct_real distance, lct_real *probability, unsigned *clamped) {
    slice s;
    lct_real change, rate, u, d_max, d;
    *clamped = 0;
    *probability = LCT_K(0.0);
    if (!finite_r(distance) || distance < LCT_K(0.0)) return LCT_ERR_INPUT;
    if (!speed_ok(ego_speed) || !speed_ok(lane->speed)) return LCT_ERR_INPUT;
    if (!finite_r(lane->mu_t)) return LCT_ERR_INPUT;
    if (!finite_r(lane->sigma) || lane->sigma < LCT_K(0.0)) return LCT_ERR_INPUT;
    if (!finite_r(lane->critical_gap) || lane->critical_gap <= LCT_K(0.0)) return LCT_ERR_INPUT;
    if (!finite_r(lane->lane_change_time) || lane->lane_change_time < LCT_K(0.0)) return LCT_ERR_INPUT;
    if (scheme != LCT_CUBIC && scheme != LCT_TRILINEAR) return LCT_ERR_INPUT;
    change = lane->lane_change_time * ego_speed;
    rate = abs_r(LCT_K(1.0) - lane->speed / ego_speed);
    u = lane->mu_t + LCT_LOG(lane->speed / lane->critical_gap);
    d_max = distance - change;
    if (d_max < LCT_K(0.0)) return LCT_OK; /* the lane change cannot finish: P = 0 */
    d = lane->critical_gap / (d_max * rate + lane->critical_gap);
    if (d > LCT_K(1.0)) d = LCT_K(1.0);
    init_slice(&s, t, scheme, lane->sigma);
    *probability = lookup_along(&s, u, d, clamped);
    return LCT_OK;
}

const char *lct_status_string(int status) {
    switch (status) {
    case LCT_OK: return "ok";
    case LCT_ERR_TRUNCATED: return "table is truncated";
    case LCT_ERR_MAGIC: return "not a lanecast table";
    case LCT_ERR_VERSION: return "unsupported table format version";
    case LCT_ERR_CRC: return "table is corrupt (CRC mismatch)";
    case LCT_ERR_INCONSISTENT: return "table header is inconsistent";
    case LCT_ERR_VALUE: return "table holds a value outside [0, 1]";
    case LCT_ERR_INPUT: return "invalid physical input";
    default: return "unknown status";
    }
}
