/* The batched draws (noise.py's standard_normals_of_seeds): sp_normals_of_seeds writes the standard
 * normals of samples start .. start + count - 1 of stream (seeds[i], stream) into row i of out, by the
 * native core's definition (sp_noise.c, included: Philox4x64-10, AS241 on fdlibm's log), so the same
 * bits as noise.py's functions and the FMUs'.
 *
 * A block of BLOCK samples at a time: Philox's blocks (the rounds of sp_philox4x64_10 with the
 * compiler's 128-bit products where it has them), then AS241's central rational function for every
 * word in a loop without branches (vectorized: the operations of sp_normal_of_bits's central branch,
 * lane by lane), then sp_normal_of_bits itself for the words outside it (|q| > 0.425, about 15 in 100),
 * gathered first so that the loop over them does not branch on each word. sp_normals_of_bits is the
 * transform alone (out[i] = sp_normal_of_bits(words[i])). Compiled with -ffp-contract=off (no fused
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

/* The normals of count <= BLOCK words into out. */
FOR_EACH_MACHINE static void transform(const uint64_t *words, int64_t count, double *out)
{
    int64_t tails[BLOCK], found = 0;
    for (int64_t i = 0; i < count; i++) {
        const double q = (exactly(words[i] >> 11) - HALF_OFFSET) * 0x1.0p-53, r = 0.180625 - q * q;
        out[i] = (q * horner(AS241_A, r)) / horner(AS241_B, r);
    }
    for (int64_t i = 0; i < count; i++) {
        tails[found] = i;
        found += fabs((exactly(words[i] >> 11) - HALF_OFFSET) * 0x1.0p-53) > 0.425;
    }
    for (int64_t t = 0; t < found; t++)
        out[tails[t]] = sp_normal_of_bits(words[tails[t]]);
}

void sp_normals_of_bits(const uint64_t *words, int64_t count, double *out)
{
    for (int64_t start = 0; start < count; start += BLOCK)
        transform(words + start, count - start < BLOCK ? count - start : BLOCK, out + start);
}

#if defined(__SIZEOF_INT128__)
__extension__ typedef unsigned __int128 product_t;

/* The four words of block of the stream of key: sp_philox4x64_10 of the counter (block, 0, 0, 0), its
 * rounds with the compiler's 128-bit products (the same integers as mulhilo64's). */
static void philox(uint64_t block, const uint64_t key[2], uint64_t *out)
{
    uint64_t c0 = block, c1 = 0, c2 = 0, c3 = 0, k0 = key[0], k1 = key[1];
    for (int i = 0; i < PHILOX_ROUNDS; i++, k0 += PHILOX_W0, k1 += PHILOX_W1) {
        const product_t p0 = (product_t)PHILOX_M0 * c0, p1 = (product_t)PHILOX_M1 * c2;
        c0 = (uint64_t)(p1 >> 64) ^ c1 ^ k0;
        c1 = (uint64_t)p1;
        c2 = (uint64_t)(p0 >> 64) ^ c3 ^ k1;
        c3 = (uint64_t)p0;
    }
    out[0] = c0;
    out[1] = c1;
    out[2] = c2;
    out[3] = c3;
}
#else
static void philox(uint64_t block, const uint64_t key[2], uint64_t *out)
{
    const uint64_t counter[4] = {block, 0, 0, 0};
    sp_philox4x64_10(counter, key, out);
}
#endif

/* The normals of samples start .. start + count - 1 of stream (seeds[i], stream) into row i of out
 * (runs x count), a block of words at a time. */
void sp_normals_of_seeds(const uint64_t *seeds, int64_t runs, uint64_t stream, int64_t count, int64_t start,
                         double *out)
{
    uint64_t words[BLOCK + 4];
    for (int64_t i = 0; i < runs; i++) {
        const uint64_t key[2] = {seeds[i], stream};
        for (int64_t done = 0; done < count; done += BLOCK) {
            const int64_t n = count - done < BLOCK ? count - done : BLOCK, first = start + done;
            const int64_t skip = first & 3;  /* the block's words before sample first */
            for (int64_t w = 0; w < skip + n; w += 4)
                philox((uint64_t)(first >> 2) + (uint64_t)(w >> 2), key, words + w);
            transform(words + skip, n, out + i * count + done);
        }
    }
}
