/* Copied verbatim by quadgen from its fixed-point runtime (quadgen/codegen/emit/fixed/runtime/qg_convert.inc):
   the converters between float and the law's raw integers. Do not edit. */
static uint8_t qg_clamped;      /* an input left its declared range (converters clamp) */
static uint8_t qg_last_clamped; /* ... during the inputs of the last step */

typedef union { float f; uint32_t u; } qg_bits_t;

/* s = v * 2^f clamped to [lo, hi] and rounded as (int32_t)(s + (s >= 0 ? 0.5f : -0.5f)) with float32
   round-to-even, bit for bit, but in integers from v's IEEE-754 bits (no float arithmetic): klo, khi are
   lo * 2^-f and hi * 2^-f as order keys of their bits (sign-magnitude read as an int32), rlo, rhi the
   rounded clamp values; NaN clamps to rlo. Both set qg_clamped. */
static inline __attribute__((always_inline)) int32_t qg_from_float(float v, int8_t f, int32_t klo, int32_t khi, int32_t rlo, int32_t rhi)
{
    qg_bits_t b;
    uint32_t m, t;
    int32_t k;
    int16_t e;
    b.f = v;
    m = b.u & 0x7FFFFFFFUL;
    k = (b.u & 0x80000000UL) ? -(int32_t)m : (int32_t)m;
    if (m > 0x7F800000UL || k < klo) {   /* NaN or below lo */
        qg_clamped = 1;
        return rlo;
    }
    if (k > khi) {
        qg_clamped = 1;
        return rhi;
    }
    e = (int16_t)(uint8_t)((uint8_t)(b.u >> 24) << 1 | (uint8_t)(b.u >> 16) >> 7);   /* byte moves, no 23-step shift */
    if (e == 0)
        return 0;                        /* zero or subnormal: |v * 2^f| < 2^-96 */
    m = (m & 0x7FFFFFUL) | 0x800000UL;
    e = (int16_t)(e - 150 + f);          /* |v| * 2^f = m * 2^e */
    if (e > 0) {
        t = (uint32_t)qg_shl((int32_t)m, (uint8_t)e);         /* + 0.5 is below half an ulp */
    } else if (e == 0) {
        t = m + (m & 1u);                                     /* a tie: to even */
    } else if (e < -25) {
        t = 0;                                                /* below 0.25 */
    } else {
        t = m + (uint32_t)qg_shl(1, (uint8_t)(-1 - e));       /* (|s| + 0.5) / 2^e, below 2^25 */
        if (t >= 0x1000000UL && (t & 1u))
            t = (t & 2u) ? t + 1u : t - 1u;                   /* to 24 bits, ties to even */
        t = (uint32_t)qg_asr((int32_t)t, (uint8_t)-e);
    }
    return (b.u & 0x80000000UL) ? -(int32_t)t : (int32_t)t;
}

/* (float)x * 2^-f, bit for bit, built in integers (rounded to 24 bits, ties to even) */
static inline __attribute__((always_inline)) float qg_to_float(int32_t x, int8_t f)
{
    qg_bits_t b;
    uint32_t m = x < 0 ? 0u - (uint32_t)x : (uint32_t)x, t;
    uint8_t r;
    int16_t e = (int16_t)(158 - f);
    if (m == 0u)
        return 0.0f;
    while (!(m & 0xFF000000UL)) {
        m <<= 8;
        e -= 8;
    }
    while (!(m & 0x80000000UL)) {
        m <<= 1;
        e -= 1;
    }
    t = m >> 8;
    r = (uint8_t)m;
    if (r > 0x80u || (r == 0x80u && (t & 1u))) {
        if (++t == 0x1000000UL) {
            t >>= 1;
            e += 1;
        }
    }
    b.u = (uint32_t)(uint8_t)((x < 0 ? 0x80u : 0u) | (uint8_t)(e >> 1)) << 24
          | (uint32_t)(uint8_t)((uint8_t)(e << 7) | ((uint8_t)(t >> 16) & 0x7Fu)) << 16 | (t & 0xFFFFUL);
    return b.f;
}

/* x << n clamped to +-lim << n (lim: a declared difference range at x's scale) */
static inline __attribute__((always_inline)) int32_t qg_sat_shl(int32_t x, uint8_t n, int32_t lim)
{
    if (x > lim || x < -lim) {
        qg_clamped = 1;
        x = x > 0 ? lim : -lim;
    }
    return QG_SHL(x, n);
}
