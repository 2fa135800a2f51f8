/* The standard normals of many words in one call (noise.py's normals_of_bits): out[i] is
 * sp_normal_of_bits(words[i]), the native core's definition (sp_noise.c, included: AS241 on fdlibm's
 * log), so the same bits as noise.py's functions and the FMUs'.
 *
 * A block of words at a time: AS241's central rational function for every word, in a loop without
 * branches (vectorized: the same operations as sp_normal_of_bits's central branch, lane by lane), then
 * sp_normal_of_bits itself for the words outside it (|q| > 0.425, about 15 in 100), gathered first so
 * that the loop over them does not branch on each word. Compiled with -ffp-contract=off (no fused
 * multiply-add), as the core.
 */
#include "sp_noise.c"

#include <string.h>

#if defined(__x86_64__) && defined(__linux__)
#define FOR_EACH_MACHINE __attribute__((target_clones("avx2", "default")))
#else
#define FOR_EACH_MACHINE
#endif

#define BLOCK 512

/* The exact double of m < 2^53 (one integer to double conversion that vectorizes without AVX-512:
 * the top 52 bits as a double's mantissa, then the last bit). */
static double exactly(uint64_t m)
{
    const uint64_t high = (m >> 1) | UINT64_C(0x4330000000000000);  /* 2^52 + (m >> 1) */
    double h;
    memcpy(&h, &high, sizeof h);
    return (h - 0x1.0p52) * 2.0 + (double)(int32_t)(m & 1);
}

FOR_EACH_MACHINE void sp_normals_of_bits(const uint64_t *words, int64_t count, double *out)
{
    int64_t tails[BLOCK];
    for (int64_t start = 0; start < count; start += BLOCK) {
        const int64_t end = count - start < BLOCK ? count : start + BLOCK;
        int64_t found = 0;
        for (int64_t i = start; i < end; i++) {
            const double q = (exactly(words[i] >> 11) - HALF_OFFSET) * 0x1.0p-53, r = 0.180625 - q * q;
            out[i] = (q * horner(AS241_A, r)) / horner(AS241_B, r);
        }
        for (int64_t i = start; i < end; i++) {
            tails[found] = i;
            found += fabs((exactly(words[i] >> 11) - HALF_OFFSET) * 0x1.0p-53) > 0.425;
        }
        for (int64_t t = 0; t < found; t++)
            out[tails[t]] = sp_normal_of_bits(words[tails[t]]);
    }
}
