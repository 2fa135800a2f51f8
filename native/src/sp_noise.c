#include "sp_noise.h"

#include <math.h>
#include <stddef.h>

/* The definition needs every product rounded before it is added (no fused multiply-add). The build
 * passes -ffp-contract=off to gcc and clang; these pragmas keep a build without it from fusing where
 * the compiler honours them (clang at its default -ffp-contract=on, MSVC). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#endif

/* Philox4x64's multipliers and Weyl key increments (Random123). */
#define PHILOX_M0 UINT64_C(0xD2E7470EE14C6C93)
#define PHILOX_M1 UINT64_C(0xCA5A826395121157)
#define PHILOX_W0 UINT64_C(0x9E3779B97F4A7C15)
#define PHILOX_W1 UINT64_C(0xBB67AE8584CAA73B)
#define PHILOX_ROUNDS 10

/* The 128-bit product a b as (hi, lo), from four 32 x 32 -> 64-bit products. */
static void mulhilo64(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t mask = UINT64_C(0xFFFFFFFF);
    const uint64_t a0 = a & mask, a1 = a >> 32, b0 = b & mask, b1 = b >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t middle = (p00 >> 32) + (p01 & mask) + (p10 & mask);  /* < 2^34 */
    *lo = (middle << 32) | (p00 & mask);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (middle >> 32);
}

void sp_philox4x64_10(const uint64_t counter[4], const uint64_t key[2], uint64_t out[4])
{
    uint64_t c0 = counter[0], c1 = counter[1], c2 = counter[2], c3 = counter[3];
    uint64_t k0 = key[0], k1 = key[1];
    int i;
    for (i = 0; i < PHILOX_ROUNDS; ++i) {
        uint64_t hi0, lo0, hi1, lo1;
        if (i > 0) {
            k0 += PHILOX_W0;
            k1 += PHILOX_W1;
        }
        mulhilo64(PHILOX_M0, c0, &hi0, &lo0);
        mulhilo64(PHILOX_M1, c2, &hi1, &lo1);
        c0 = hi1 ^ c1 ^ k0;
        c1 = lo1;
        c2 = hi0 ^ c3 ^ k1;
        c3 = lo0;
    }
    out[0] = c0;
    out[1] = c1;
    out[2] = c2;
    out[3] = c3;
}

double sp_uniform_of_bits(uint64_t w)
{
    return (double)(w >> 11) * 0x1.0p-53;
}

/* fdlibm's log (e_log.c): ln 2 in two parts (the high one with 32 trailing zero bits) and Lg1..Lg7. */
static const double LN2_HI = 0x1.62e42fee00000p-1;
static const double LN2_LO = 0x1.a39ef35793c76p-33;
static const double LG[7] = {0x1.5555555555593p-1, 0x1.999999997fa04p-2, 0x1.2492494229359p-2,
                             0x1.c71c51d8e78afp-3, 0x1.7466496cb03dep-3, 0x1.39a09d078c69fp-3,
                             0x1.2f112df3e5244p-3};
static const double SQRT_HALF = 0x1.6a09e667f3bcdp-1;

double sp_portable_log(double x)
{
    int k;
    double m = frexp(x, &k);  /* x = m 2^k, 0.5 <= m < 1, exact */
    double f, s, z, w, t1, t2, r, hfsq, dk;
    if (m < SQRT_HALF) {
        m = m * 2.0;
        k -= 1;
    }
    f = m - 1.0;
    s = f / (2.0 + f);
    z = s * s;
    w = z * z;
    t1 = w * (LG[1] + w * (LG[3] + w * LG[5]));
    t2 = z * (LG[0] + w * (LG[2] + w * (LG[4] + w * LG[6])));
    r = t2 + t1;
    hfsq = 0.5 * f * f;
    dk = (double)k;
    return dk * LN2_HI - ((hfsq - (s * (hfsq + r) + dk * LN2_LO)) - f);
}

/* AS241 PPND16 (Wichura 1988): numerators A, C, E and denominators B, D, F, constant term first. */
static const double AS241_A[8] = {3.3871328727963666080e0, 1.3314166789178437745e+2, 1.9715909503065514427e+3,
                                  1.3731693765509461125e+4, 4.5921953931549871457e+4, 6.7265770927008700853e+4,
                                  3.3430575583588128105e+4, 2.5090809287301226727e+3};
static const double AS241_B[8] = {1.0, 4.2313330701600911252e+1, 6.8718700749205790830e+2,
                                  5.3941960214247511077e+3, 2.1213794301586595867e+4, 3.9307895800092710610e+4,
                                  2.8729085735721942674e+4, 5.2264952788528545610e+3};
static const double AS241_C[8] = {1.42343711074968357734e0, 4.63033784615654529590e0, 5.76949722146069140550e0,
                                  3.64784832476320460504e0, 1.27045825245236838258e0, 2.41780725177450611770e-1,
                                  2.27238449892691845833e-2, 7.74545014278341407640e-4};
static const double AS241_D[8] = {1.0, 2.05319162663775882187e0, 1.67638483018380384940e0,
                                  6.89767334985100004550e-1, 1.48103976427480074590e-1, 1.51986665636164571966e-2,
                                  5.47593808499534494600e-4, 1.05075007164441684324e-9};
static const double AS241_E[8] = {6.65790464350110377720e0, 5.46378491116411436990e0, 1.78482653991729133580e0,
                                  2.96560571828504891230e-1, 2.65321895265761230930e-2, 1.24266094738807843860e-3,
                                  2.71155556874348757815e-5, 2.01033439929228813265e-7};
static const double AS241_F[8] = {1.0, 5.99832206555887937690e-1, 1.36929880922735805310e-1,
                                  1.48753612908506148525e-2, 7.86869131145613259100e-4, 1.84631831751005468180e-5,
                                  1.42151175831644588870e-7, 2.04426310338993978564e-15};
/* 2^52 - 1/2: (w >> 11) - HALF_OFFSET is (U - 1/2) 2^53, exactly. */
static const double HALF_OFFSET = 4503599627370495.5;
static const double TAIL = 0x1.e8a37a45fc32ep-37;  /* exp(-25) rounded: AS241's r <= 5, decided on p */

/* Horner's rule, highest coefficient first (as noise.py). */
static double horner(const double c[8], double r)
{
    double value = c[7];
    int i;
    for (i = 6; i >= 0; --i) {
        value = value * r + c[i];
    }
    return value;
}

double sp_normal_of_bits(uint64_t w)
{
    const double q = ((double)(w >> 11) - HALF_OFFSET) * 0x1.0p-53;
    double p, s, r, value;
    if (fabs(q) <= 0.425) {
        r = 0.180625 - q * q;
        return (q * horner(AS241_A, r)) / horner(AS241_B, r);
    }
    p = 0.5 - fabs(q);
    s = sqrt(-sp_portable_log(p));
    if (p >= TAIL) {
        r = s - 1.6;
        value = horner(AS241_C, r) / horner(AS241_D, r);
    } else {
        r = s - 5.0;
        value = horner(AS241_E, r) / horner(AS241_F, r);
    }
    return q < 0.0 ? -value : value;
}

sp_status sp_generator_init(sp_generator *g, uint64_t seed, unsigned stream)
{
    if (g == NULL) {
        return SP_ERROR_NULL_ARGUMENT;
    }
    g->key[0] = seed;
    g->key[1] = stream;
    g->index = 0;
    g->block_index = UINT64_MAX;
    return SP_OK;
}

void sp_generator_seek(sp_generator *g, uint64_t index)
{
    g->index = index;
}

uint64_t sp_generator_next(sp_generator *g)
{
    const uint64_t block = g->index >> 2;
    uint64_t word;
    if (block != g->block_index) {
        const uint64_t counter[4] = {block, 0, 0, 0};
        sp_philox4x64_10(counter, g->key, g->block);
        g->block_index = block;
    }
    word = g->block[g->index & 3u];
    g->index += 1;
    return word;
}

double sp_generator_uniform(sp_generator *g)
{
    return sp_uniform_of_bits(sp_generator_next(g));
}

double sp_generator_standard_normal(sp_generator *g)
{
    return sp_normal_of_bits(sp_generator_next(g));
}
