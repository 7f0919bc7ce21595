/* Copied verbatim by quadgen from its fixed-point runtime (quadgen/codegen/emit/fixed/runtime/qg_fixed.h). Do not edit. */
/* Integer helpers of the fixed-point law (16-bit multiplies, int32 results; no 64-bit, no division). */
#ifndef QG_FIXED_H
#define QG_FIXED_H

#include <stdint.h>

#ifdef __AVR__
#include <avr/pgmspace.h>
#define QG_ROM PROGMEM
#define QG_ROM_READ32(p) ((int32_t)pgm_read_dword(p))
#define QG_ROM_LOW16(p) ((uint16_t)pgm_read_word(p))   /* the low half of an int32 (little endian) */
#else
#define QG_ROM
#define QG_ROM_READ32(p) (*(p))
#define QG_ROM_LOW16(p) ((uint16_t)*(p))
#endif


/* The AVR has no barrel shifter and avr-gcc loops over 32-bit shifts by anything but 1, 2 and
   multiples of 8. Shifts are therefore taken apart into byte moves and single steps; the empty asm
   keeps gcc from merging the steps back into one looped shift. With a constant amount (every
   shift of the generated code but the table normalisations) the tests fold away at compile time. */
#ifdef __AVR__
#define QG_OPAQUE(x) __asm__("" : "+r"(x))
#else
#define QG_OPAQUE(x) ((void)0)
#endif

/* x >> n (arithmetic), n in [0, 31], in byte moves and single steps right */
static inline __attribute__((always_inline)) int32_t qg_asr_steps(int32_t x, uint8_t n)
{
    if (n & 16) {
        int16_t h = (int16_t)(x >> 16);
        QG_OPAQUE(h);
        if (n & 8) { h >>= 8; QG_OPAQUE(h); }
        if (n & 4) { h >>= 4; QG_OPAQUE(h); }
        h >>= (n & 3);
        return h;
    }
    if (n & 8) { x >>= 8; QG_OPAQUE(x); }
    if (n & 4) { x >>= 2; QG_OPAQUE(x); x >>= 2; QG_OPAQUE(x); }
    if (n & 2) { x >>= 2; QG_OPAQUE(x); }
    if (n & 1) { x >>= 1; }
    return x;
}

/* x << n without the undefined behaviour of shifting negative signed values, n in [0, 31], in byte
   moves and single steps left */
static inline __attribute__((always_inline)) int32_t qg_shl_steps(int32_t x, uint8_t n)
{
    uint32_t u = (uint32_t)x;
    if (n & 16) {
        uint16_t l = (uint16_t)u;
        QG_OPAQUE(l);
        if (n & 8) { l <<= 8; QG_OPAQUE(l); }
        if (n & 4) { l <<= 4; QG_OPAQUE(l); }
        l <<= (n & 3);
        return (int32_t)((uint32_t)l << 16);
    }
    if (n & 8) { u <<= 8; QG_OPAQUE(u); }
    if (n & 4) { u <<= 2; QG_OPAQUE(u); u <<= 2; QG_OPAQUE(u); }
    if (n & 2) { u <<= 2; QG_OPAQUE(u); }
    if (n & 1) { u <<= 1; }
    return (int32_t)u;
}
#ifdef __AVR__
/* x >> (8 - m) for m in {1, 2}: m steps left of x's 40-bit sign extension, then its top four bytes
   (a shift by 7 in 9 cycles, by 6 in 14, instead of 28 and 24) */
static inline __attribute__((always_inline)) int32_t qg_asr_up(int32_t x, uint8_t m)
{
    int32_t r;
    uint8_t s;
    __asm__("lsl %A[x]\n\t" "rol %B[x]\n\t" "rol %C[x]\n\t" "rol %D[x]\n\t" "sbc %[s], %[s]"
            : [x] "+r"(x), [s] "=r"(s));
    if (m == 2)
        __asm__("lsl %A[x]\n\t" "rol %B[x]\n\t" "rol %C[x]\n\t" "rol %D[x]\n\t" "rol %[s]"
                : [x] "+r"(x), [s] "+r"(s));
    __asm__("mov %A[r], %B[x]\n\t" "mov %B[r], %C[x]\n\t" "mov %C[r], %D[x]\n\t" "mov %D[r], %[s]"
            : [r] "=&r"(r) : [x] "r"(x), [s] "r"(s));
    return r;
}

/* u << (8 - m) for m in {1, 2}: u << 8 over a zero byte, m steps right, then its low four bytes */
static inline __attribute__((always_inline)) uint32_t qg_shl_down(uint32_t u, uint8_t m)
{
    uint32_t r;
    uint8_t z;
    __asm__("clr %[z]\n\t" "lsr %D[u]\n\t" "ror %C[u]\n\t" "ror %B[u]\n\t" "ror %A[u]\n\t" "ror %[z]"
            : [u] "+r"(u), [z] "=&r"(z));
    if (m == 2)
        __asm__("lsr %D[u]\n\t" "ror %C[u]\n\t" "ror %B[u]\n\t" "ror %A[u]\n\t" "ror %[z]"
                : [u] "+r"(u), [z] "+r"(z));
    __asm__("mov %A[r], %[z]\n\t" "mov %B[r], %A[u]\n\t" "mov %C[r], %B[u]\n\t" "mov %D[r], %C[u]"
            : [r] "=&r"(r) : [u] "r"(u), [z] "r"(z));
    return r;
}
#endif

/* x >> n (arithmetic) and x << n, n in [0, 31]: a constant n whose last three bits are 6 or 7 in
   byte moves and one or two steps the other way */
static inline __attribute__((always_inline)) int32_t qg_asr(int32_t x, uint8_t n)
{
#ifdef __AVR__
    if (__builtin_constant_p(n) && (n & 7) >= 6)
        return qg_asr_up(qg_asr_steps(x, n & 24), 8 - (n & 7));
#endif
    return qg_asr_steps(x, n);
}

static inline __attribute__((always_inline)) int32_t qg_shl(int32_t x, uint8_t n)
{
#ifdef __AVR__
    if (__builtin_constant_p(n) && (n & 7) >= 6)
        return (int32_t)qg_shl_down((uint32_t)qg_shl_steps(x, n & 24), 8 - (n & 7));
#endif
    return qg_shl_steps(x, n);
}
#define QG_SHL(x, n) qg_shl((x), (n))

/* 16 x 16 -> 32 multiply. On the AVR inline (Atmel AVR201's muls16x16_32 with the hardware
   multiplier, ~20 cycles): a call of libgcc's __mulhisi3 costs more and clobbers 12 registers. */
static inline __attribute__((always_inline)) int32_t qg_mul(int16_t a, int16_t b)
{
#ifdef __AVR__
    int32_t r;
    uint8_t z;
    __asm__("clr %[z]\n\t"
            "muls %B[a], %B[b]\n\t"
            "movw %C[r], r0\n\t"
            "mul %A[a], %A[b]\n\t"
            "movw %A[r], r0\n\t"
            "mulsu %B[a], %A[b]\n\t"
            "sbc %D[r], %[z]\n\t"
            "add %B[r], r0\n\t"
            "adc %C[r], r1\n\t"
            "adc %D[r], %[z]\n\t"
            "mulsu %B[b], %A[a]\n\t"
            "sbc %D[r], %[z]\n\t"
            "add %B[r], r0\n\t"
            "adc %C[r], r1\n\t"
            "adc %D[r], %[z]\n\t"
            "clr __zero_reg__"
            : [r] "=&r"(r), [z] "=&r"(z)
            : [a] "a"(a), [b] "a"(b));
    return r;
#else
    return (int32_t)a * b;
#endif
}

/* the top 16 bits of a 31-bit value, and x >> 15 for |x| < 2^30, without a shift loop */
#define QG_HI15(a) ((int16_t)(((uint32_t)(a) << 1) >> 16))
/* shifts of an int16 signal by a constant (|raw| < 2^14): avr-gcc emits every 16-bit constant shift
   inline, two cycles a bit; the left shift through uint16_t (no signed overflow in C) */
#define QG_ASR16(x, n) ((int16_t)((int16_t)(x) >> (n)))
#define QG_SHL16(x, n) ((int16_t)(uint16_t)((uint16_t)(x) << (n)))
/* QG_HI15(QG_SHL(a, k)) in one shift of k + 1 (byte moves where they apply), for |a << k| < 2^30 */
#define QG_HI15_SHL(a, k) ((int16_t)((uint32_t)qg_shl((a), (uint8_t)((k) + 1)) >> 16))
#define QG_SR15(x) (((int32_t)((uint32_t)(x) << 1)) >> 16)

#ifdef __AVR__
/* Pieces of the 32 x 16 and 32 x 32 asm blocks (operands [a] int32, [c] int32 scratch, [z] zero):
   a split into ah = bits 15..30 (r16..r17) and al = bits 0..14 (r20..r21) */
#define QG_ASM_SPLIT_A \
    "movw r20, %A[a]\n\t" "andi r21, 0x7F\n\t" "lsl %B[a]\n\t" "rol %C[a]\n\t" "rol %D[a]\n\t" \
    "movw r16, %C[a]\n\t" "clr %[z]\n\t"
/* a = ah * k (AVR201 muls16x16_32), k in upper registers lo, hi (asm operand text) */
#define QG_ASM_AH_TIMES_IN(lo, hi) \
    "muls r17, " hi "\n\t" "movw %C[a], r0\n\t" "mul r16, " lo "\n\t" "movw %A[a], r0\n\t" \
    "mulsu r17, " lo "\n\t" "sbc %D[a], %[z]\n\t" "add %B[a], r0\n\t" "adc %C[a], r1\n\t" \
    "adc %D[a], %[z]\n\t" "mulsu " hi ", r16\n\t" "sbc %D[a], %[z]\n\t" "add %B[a], r0\n\t" \
    "adc %C[a], r1\n\t" "adc %D[a], %[z]\n\t"
/* a += c >> 15 (c's bits 15..30 in C, D after one step left, the sign, from the carry, above) */
#define QG_ASM_ADD_C15 \
    "lsl %B[c]\n\t" "rol %C[c]\n\t" "rol %D[c]\n\t" "sbc %A[c], %A[c]\n\t" "add %A[a], %C[c]\n\t" \
    "adc %B[a], %D[c]\n\t" "adc %C[a], %A[c]\n\t" "adc %D[a], %A[c]\n\t" "clr __zero_reg__"
#endif

/* (a * b) >> 15 for |a| < 2^30 and a 16-bit b, within one unit (two 16 x 16 products) */
#ifdef __AVR__
/* the same two products and truncation in one block: a split once into r16..r17 (ah) and
   r20..r21 (al), b in r18..r19, all clobbered (see QG_ASM_MULK_BODY) */
#define QG_ASM_MULW_BODY \
    QG_ASM_SPLIT_A \
    QG_ASM_AH_TIMES_IN("r18", "r19")  /* a = ah b */ \
    /* c = al b */ \
    "muls r21, r19\n\t" "movw %C[c], r0\n\t" "mul r20, r18\n\t" "movw %A[c], r0\n\t" \
    "mul r21, r18\n\t"        /* al's high byte is under 0x80: no sign */ \
    "add %B[c], r0\n\t" "adc %C[c], r1\n\t" "adc %D[c], %[z]\n\t" \
    "mulsu r19, r20\n\t" "sbc %D[c], %[z]\n\t" "add %B[c], r0\n\t" "adc %C[c], r1\n\t" "adc %D[c], %[z]\n\t" \
    QG_ASM_ADD_C15
#define QG_ASM_MULW_CLOBBERS "r16", "r17", "r18", "r19", "r20", "r21"
#endif

static inline __attribute__((always_inline)) int32_t qg_mulw(int32_t a, int16_t b)
{
#ifdef __AVR__
    int32_t c;
    uint8_t z;
    if (__builtin_constant_p(b))
        __asm__("ldi r18, lo8(%[b])\n\t" "ldi r19, hi8(%[b])\n\t"
                QG_ASM_MULW_BODY
                : [a] "+r"(a), [c] "=&r"(c), [z] "=&r"(z)
                : [b] "i"(b)
                : QG_ASM_MULW_CLOBBERS);
    else
        __asm__("movw r18, %[b]\n\t"
                QG_ASM_MULW_BODY
                : [a] "+r"(a), [c] "=&r"(c), [z] "=&r"(z)
                : [b] "r"(b)
                : QG_ASM_MULW_CLOBBERS);
    return a;
#else
    return qg_mul(QG_HI15(a), b) + QG_SR15(qg_mul((int16_t)(a & 0x7FFF), b));
#endif
}

/* (a * k) >> 30 for |a| < 2^30 and k = kh 2^15 + kl (kl in [0, 2^15)), from the three larger
   16 x 16 products: ah kh + floor((ah kl + al kh - lo) / 2^15), lo the two cross products' low-byte
   products (each under 2^16, not computed); the cross sum fits int32 and is truncated once. The
   result is at most six units below the exact one (and never above it). */
#ifdef __AVR__
/* The block needs all eight upper registers that mulsu reads (r16..r23): a split into r16..r17 (ah)
   and r20..r21 (al), k into r18..r19 (kh) and r22..r23 (kl) inside the block. Clobbered, not
   operands: operands of that class ("a") can leave gcc's reload no register at all in a crowded
   step ("can't find a register in class SIMPLE_LD_REGS", seen with fl-lqi at 500 Hz); clobbered
   registers it only spills around the block. (kh, kl as register variables in r18, r22: 0.2 %
   faster over the three full steps, but they are still operands reload has to place.) */
#define QG_ASM_MULK_BODY \
    QG_ASM_SPLIT_A \
    QG_ASM_AH_TIMES_IN("r18", "r19")  /* a = ah kh */ \
    /* c = ah kl, but for the low bytes' product */ \
    "muls r17, r23\n\t" "movw %C[c], r0\n\t" "clr %B[c]\n\t" "mulsu r17, r22\n\t" "sbc %D[c], %[z]\n\t" \
    "add %B[c], r0\n\t" "adc %C[c], r1\n\t" "adc %D[c], %[z]\n\t" \
    "mul r23, r16\n\t"        /* kl's high byte is under 0x80: no sign */ \
    "add %B[c], r0\n\t" "adc %C[c], r1\n\t" "adc %D[c], %[z]\n\t" \
    /* c += al kh, but for the low bytes' product */ \
    "muls r21, r19\n\t" "add %C[c], r0\n\t" "adc %D[c], r1\n\t" "mulsu r19, r20\n\t" "sbc %D[c], %[z]\n\t" \
    "add %B[c], r0\n\t" "adc %C[c], r1\n\t" "adc %D[c], %[z]\n\t" \
    "mul r21, r18\n\t"        /* al's high byte is under 0x80: no sign */ \
    "add %B[c], r0\n\t" "adc %C[c], r1\n\t" "adc %D[c], %[z]\n\t" \
    QG_ASM_ADD_C15
#define QG_ASM_MULK_CLOBBERS "r16", "r17", "r18", "r19", "r20", "r21", "r22", "r23"
#endif

/* constants kh, kl (every call of the generated code) are loaded with ldi in the block, others
   moved in */
static inline __attribute__((always_inline)) int32_t qg_mulk(int32_t a, int16_t kh, int16_t kl)
{
#ifdef __AVR__
    int32_t c;
    uint8_t z;
    if (__builtin_constant_p(kh) && __builtin_constant_p(kl))
        __asm__("ldi r18, lo8(%[kh])\n\t" "ldi r19, hi8(%[kh])\n\t" "ldi r22, lo8(%[kl])\n\t" "ldi r23, hi8(%[kl])\n\t"
                QG_ASM_MULK_BODY
                : [a] "+r"(a), [c] "=&r"(c), [z] "=&r"(z)
                : [kh] "i"(kh), [kl] "i"(kl)
                : QG_ASM_MULK_CLOBBERS);
    else
        __asm__("movw r18, %[kh]\n\t" "movw r22, %[kl]\n\t"
                QG_ASM_MULK_BODY
                : [a] "+r"(a), [c] "=&r"(c), [z] "=&r"(z)
                : [kh] "r"(kh), [kl] "r"(kl)
                : QG_ASM_MULK_CLOBBERS);
    return a;
#else
    const int16_t ah = QG_HI15(a), al = (int16_t)(a & 0x7FFF);
    const int32_t lo = (int32_t)((uint16_t)(uint8_t)ah * (uint8_t)kl) + (int32_t)((uint16_t)(uint8_t)al * (uint8_t)kh);
    return qg_mul(ah, kh) + ((qg_mul(ah, kl) + qg_mul(al, kh) - lo) >> 15);
#endif
}

/* (a * b) >> 30 for |a|, |b| < 2^30, within six units: qg_mulk with b split at run time (in the
   block: kh = b's bits 15..30, kl = its bits 0..14) */
static inline __attribute__((always_inline)) int32_t qg_mulf(int32_t a, int32_t b)
{
#ifdef __AVR__
    int32_t c;
    uint8_t z;
    __asm__("movw r22, %A[b]\n\t" "andi r23, 0x7F\n\t" "movw r18, %C[b]\n\t" "mov __tmp_reg__, %B[b]\n\t"
            "lsl __tmp_reg__\n\t" "rol r18\n\t" "rol r19\n\t"
            QG_ASM_MULK_BODY
            : [a] "+r"(a), [c] "=&r"(c), [z] "=&r"(z)
            : [b] "r"(b)
            : QG_ASM_MULK_CLOBBERS);
    return a;
#else
    return qg_mulk(a, QG_HI15(b), (int16_t)(b & 0x7FFF));
#endif
}

/* qg_mulf(a, a) with two products (its two cross products are the same one) */
static inline __attribute__((always_inline)) int32_t qg_sqf(int32_t a)
{
#ifdef __AVR__
    /* in one block: a split as for qg_mulk, c = ah al, a = ah ah, a += c >> 15 twice */
    int32_t c;
    uint8_t z;
    __asm__(QG_ASM_SPLIT_A
            "muls r17, r21\n\t" "movw %C[c], r0\n\t" "mul r16, r20\n\t" "movw %A[c], r0\n\t"
            "mulsu r17, r20\n\t" "sbc %D[c], %[z]\n\t" "add %B[c], r0\n\t" "adc %C[c], r1\n\t"
            "adc %D[c], %[z]\n\t" "mul r21, r16\n\t" "add %B[c], r0\n\t"
            "adc %C[c], r1\n\t" "adc %D[c], %[z]\n\t"
            "muls r17, r17\n\t" "movw %C[a], r0\n\t" "mul r16, r16\n\t" "movw %A[a], r0\n\t"
            "mulsu r17, r16\n\t" "sbc %D[a], %[z]\n\t" "add %B[a], r0\n\t" "adc %C[a], r1\n\t"
            "adc %D[a], %[z]\n\t" "mulsu r17, r16\n\t" "sbc %D[a], %[z]\n\t" "add %B[a], r0\n\t"
            "adc %C[a], r1\n\t" "adc %D[a], %[z]\n\t"
            "lsl %B[c]\n\t" "rol %C[c]\n\t" "rol %D[c]\n\t" "sbc %A[c], %A[c]\n\t"
            "add %A[a], %C[c]\n\t" "adc %B[a], %D[c]\n\t" "adc %C[a], %A[c]\n\t" "adc %D[a], %A[c]\n\t"
            "add %A[a], %C[c]\n\t" "adc %B[a], %D[c]\n\t" "adc %C[a], %A[c]\n\t" "adc %D[a], %A[c]\n\t"
            "clr __zero_reg__"
            : [a] "+r"(a), [c] "=&r"(c), [z] "=&r"(z)
            :
            : "r16", "r17", "r20", "r21");
    return a;
#else
    const int16_t ah = QG_HI15(a), al = (int16_t)(a & 0x7FFF);
    const int32_t cross = QG_SR15(qg_mul(ah, al));
    return qg_mul(ah, ah) + cross + cross;
#endif
}

/* (a * b) >> 30 for |a|, |b| < 2^30 from the 24-bit operands A = a >> 7, B = b >> 7 (bits 7..30):
   the top 32 bits of the 48-bit A B, its products of low bytes left out (A0 B0, and the low bytes of
   A1 B0 and A0 B1). R = floor-ish(A B / 2^16) is at most 3 units below A B / 2^16; the operands'
   truncation (a - 2^7 A in [0, 127]) is the emitter's to bound. Eight 8 x 8 products where qg_mulf
   takes ten and a run-time split of b: the precision between qg_mulw's and qg_mulf's. */
#ifdef __AVR__
/* a, b copied into r16..r19, r20..r23 (mulsu reads only these) and shifted left once: A is
   r17 (A0), r18 (A1), r19 (A2, signed), B is r21, r22, r23; the result goes into a's registers.
   A signed partial product at R's bytes 1..2 (0..1) is sign-extended by subtracting its sign (the
   carry after muls/mulsu) from the byte (bytes) above before it is added. */
#define QG_ASM_A24 \
    "movw r16, %A[a]\n\t" "movw r18, %C[a]\n\t" "lsl r16\n\t" "rol r17\n\t" "rol r18\n\t" "rol r19\n\t"
/* the product of A (r17..r19) and B (r21..r23) into a's registers */
#define QG_ASM_MUL24_BODY \
    QG_ASM_A24 \
    "clr %[z]\n\t" \
    "muls r19, r23\n\t" "movw %C[a], r0\n\t"                       /* A2 B2 at bytes 2..3 */ \
    "mul r18, r22\n\t" "movw %A[a], r0\n\t"                        /* A1 B1 at bytes 0..1 */ \
    "mulsu r19, r22\n\t" "sbc %D[a], %[z]\n\t" "add %B[a], r0\n\t" "adc %C[a], r1\n\t" "adc %D[a], %[z]\n\t" \
    "mulsu r23, r18\n\t" "sbc %D[a], %[z]\n\t" "add %B[a], r0\n\t" "adc %C[a], r1\n\t" "adc %D[a], %[z]\n\t" \
    "mulsu r19, r21\n\t" "sbc %C[a], %[z]\n\t" "sbc %D[a], %[z]\n\t" \
    "add %A[a], r0\n\t" "adc %B[a], r1\n\t" "adc %C[a], %[z]\n\t" "adc %D[a], %[z]\n\t" \
    "mulsu r23, r17\n\t" "sbc %C[a], %[z]\n\t" "sbc %D[a], %[z]\n\t" \
    "add %A[a], r0\n\t" "adc %B[a], r1\n\t" "adc %C[a], %[z]\n\t" "adc %D[a], %[z]\n\t" \
    "mul r18, r21\n\t" "add %A[a], r1\n\t" "adc %B[a], %[z]\n\t" "adc %C[a], %[z]\n\t" "adc %D[a], %[z]\n\t" \
    "mul r17, r22\n\t" "add %A[a], r1\n\t" "adc %B[a], %[z]\n\t" "adc %C[a], %[z]\n\t" "adc %D[a], %[z]\n\t" \
    "clr __zero_reg__"
#endif
static inline __attribute__((always_inline)) int32_t qg_mul24(int32_t a, int32_t b)
{
#ifdef __AVR__
    uint8_t z;
    if (__builtin_constant_p(b))  /* a constant's 24-bit form loaded as it is */
        __asm__("ldi r21, lo8(%[k])\n\t" "ldi r22, hi8(%[k])\n\t" "ldi r23, hlo8(%[k])\n\t"
                QG_ASM_MUL24_BODY
                : [a] "+r"(a), [z] "=&r"(z)
                : [k] "i"(b >> 7)
                : "r16", "r17", "r18", "r19", "r21", "r22", "r23");
    else
        __asm__("movw r20, %A[b]\n\t" "movw r22, %C[b]\n\t" "lsl r20\n\t" "rol r21\n\t" "rol r22\n\t" "rol r23\n\t"
                QG_ASM_MUL24_BODY
                : [a] "+r"(a), [z] "=&r"(z)
                : [b] "r"(b)
                : "r16", "r17", "r18", "r19", "r20", "r21", "r22", "r23");
    return a;
#else
    const int32_t A = qg_asr(a, 7), B = qg_asr(b, 7);
    const int32_t a2 = A >> 16, b2 = B >> 16;                 /* signed top bytes */
    const uint32_t a1 = ((uint32_t)A >> 8) & 0xFFu, a0 = (uint32_t)A & 0xFFu;
    const uint32_t b1 = ((uint32_t)B >> 8) & 0xFFu, b0 = (uint32_t)B & 0xFFu;
    uint32_t r = (uint32_t)(a2 * b2) << 16;
    r += a1 * b1;
    r += (uint32_t)(a2 * (int32_t)b1 + b2 * (int32_t)a1) << 8;
    r += (uint32_t)(a2 * (int32_t)b0 + b2 * (int32_t)a0);
    r += (a1 * b0) >> 8;
    r += (a0 * b1) >> 8;
    return (int32_t)r;
#endif
}

/* qg_mul24(a, a): A^2 = A2^2 2^32 + 2 A2 A1 2^24 + (A1^2 + 2 A2 A0) 2^16 + 2 A1 A0 2^8 + A0^2, A0^2
   and the low byte of 2 A1 A0 left out: at most 2 units below A^2 / 2^16, five 8 x 8 products */
static inline __attribute__((always_inline)) int32_t qg_sq24(int32_t a)
{
#ifdef __AVR__
    uint8_t z, s;
    __asm__(QG_ASM_A24
            "clr %[z]\n\t"
            "muls r19, r19\n\t" "movw %C[a], r0\n\t"                       /* A2^2 at bytes 2..3 */
            "mul r18, r18\n\t" "movw %A[a], r0\n\t"                        /* A1^2 at bytes 0..1 */
            "mulsu r19, r18\n\t" "lsl r0\n\t" "rol r1\n\t" "sbc %[s], %[s]\n\t"  /* 2 A2 A1, 17 bits */
            "add %B[a], r0\n\t" "adc %C[a], r1\n\t" "adc %D[a], %[s]\n\t"
            "mulsu r19, r17\n\t" "lsl r0\n\t" "rol r1\n\t" "sbc %[s], %[s]\n\t"  /* 2 A2 A0 */
            "add %A[a], r0\n\t" "adc %B[a], r1\n\t" "adc %C[a], %[s]\n\t" "adc %D[a], %[s]\n\t"
            "mul r18, r17\n\t" "lsl r0\n\t" "rol r1\n\t" "clr %[s]\n\t" "rol %[s]\n\t"  /* (2 A1 A0) >> 8 */
            "add %A[a], r1\n\t" "adc %B[a], %[s]\n\t" "adc %C[a], %[z]\n\t" "adc %D[a], %[z]\n\t"
            "clr __zero_reg__"
            : [a] "+r"(a), [z] "=&r"(z), [s] "=&r"(s)
            :
            : "r16", "r17", "r18", "r19");
    return a;
#else
    const int32_t A = qg_asr(a, 7);
    const int32_t a2 = A >> 16;
    const uint32_t a1 = ((uint32_t)A >> 8) & 0xFFu, a0 = (uint32_t)A & 0xFFu;
    uint32_t r = (uint32_t)(a2 * a2) << 16;
    r += a1 * a1;
    r += (uint32_t)(2 * a2 * (int32_t)a1) << 8;
    r += (uint32_t)(2 * a2 * (int32_t)a0);
    r += (2u * a1 * a0) >> 8;
    return (int32_t)r;
#endif
}

/* x >> n for n >= 0, x << -n otherwise */
static inline int32_t qg_shr_var(int32_t x, int8_t n)
{
    return n >= 0 ? qg_asr(x, (uint8_t)n) : qg_shl(x, (uint8_t)-n);
}

/* the low bits that hold every shift amount up to m (a constant) */
#define QG_SHIFT_MASK(m) ((m) < 2 ? 1u : (m) < 4 ? 3u : (m) < 8 ? 7u : (m) < 16 ? 15u : 31u)

/* qg_shr_var of an n known to lie in [lo, hi] (constants): the tests of shift bits that n cannot
   have, and of the direction it cannot take, fold away */
static inline __attribute__((always_inline)) int32_t qg_shr_in(int32_t x, int8_t n, int8_t lo, int8_t hi)
{
    if (lo >= 0 || (hi > 0 && n >= 0))
        return qg_asr(x, (uint8_t)((uint8_t)n & QG_SHIFT_MASK(hi)));
    return qg_shl(x, (uint8_t)((uint8_t)-n & QG_SHIFT_MASK(-lo)));
}

/* clamp x - lo of a table input to its span [0, hi] */
static inline int32_t qg_span(int32_t x, int32_t hi)
{
    return x < 0 ? 0 : (x > hi ? hi : x);
}

/* floor(d * fr / 2^16) of a signed d and an unsigned fr: the high half of one 16 x 16 product */
static inline __attribute__((always_inline)) int16_t qg_mulhi_su(int16_t d, uint16_t fr)
{
#ifdef __AVR__
    int16_t h;
    uint8_t l, z;
    __asm__("clr %[z]\n\t"
            "mulsu %B[d], %B[f]\n\t"
            "movw %A[h], r0\n\t"
            "mul %A[d], %A[f]\n\t"
            "mov %[l], r1\n\t"
            "mul %A[d], %B[f]\n\t"
            "add %[l], r0\n\t"
            "adc %A[h], r1\n\t"
            "adc %B[h], %[z]\n\t"
            "mulsu %B[d], %A[f]\n\t"
            "sbc %B[h], %[z]\n\t"
            "add %[l], r0\n\t"
            "adc %A[h], r1\n\t"
            "adc %B[h], %[z]\n\t"
            "clr __zero_reg__"
            : [h] "=&r"(h), [l] "=&r"(l), [z] "=&r"(z)
            : [d] "a"(d), [f] "a"(fr));
    return h;
#else
    return (int16_t)(((int32_t)d * fr) >> 16);
#endif
}

/* linear interpolation in cell e >> 16 of an int32 table at the 16-bit fraction e & 0xFFFF of the
   cell (consecutive entries differ by less than 2^15 by construction). The tables are read with
   lpm: they must lie in the first 64 KB of flash (the generator bounds their total size). */
static inline int32_t qg_lut(const int32_t *t, uint32_t e)
{
    const int32_t *c = &t[(uint16_t)(e >> 16)];
#ifdef __AVR__
    /* the entry and the next one's low half in one pass of lpm Z+ (no second address) */
    int32_t y0;
    int16_t d;
    __asm__("lpm %A[y], Z+\n\t" "lpm %B[y], Z+\n\t" "lpm %C[y], Z+\n\t" "lpm %D[y], Z+\n\t"
            "lpm %A[d], Z+\n\t" "lpm %B[d], Z\n\t" "sub %A[d], %A[y]\n\t" "sbc %B[d], %B[y]"
            : [y] "=&r"(y0), [d] "=&a"(d), "+z"(c));
    return y0 + qg_mulhi_su(d, (uint16_t)e);
#else
    const int32_t y0 = QG_ROM_READ32(c);
    return y0 + qg_mulhi_su((int16_t)(uint16_t)(QG_ROM_LOW16(c + 1) - (uint16_t)y0), (uint16_t)e);
#endif
}

/* floor(sqrt(v)) of v in [0, 2^30), bit by bit (no multiply, no division) */
static inline int32_t qg_isqrt(int32_t v)
{
    uint32_t x = v > 0 ? (uint32_t)v : 0u, res = 0u, bit = 1UL << 28;
    while (bit > x) {
        bit >>= 2;
    }
    while (bit != 0u) {
        if (x >= res + bit) {
            x -= res + bit;
            res = (res >> 1) + bit;
        } else {
            res >>= 1;
        }
        bit >>= 2;
    }
    return (int32_t)res;
}

#endif /* QG_FIXED_H */
