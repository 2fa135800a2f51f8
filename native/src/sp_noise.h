/* Seeded random streams of the native core: the definition of suspension_preview/core/noise.py, in C.
 *
 * Sample n of stream (seed, stream) is a pure function of (seed, stream, n), the same bits as in Python
 * (docs/random_streams.md):
 *   - bits: Philox4x64-10 (Salmon et al. 2011, the Random123 reference) with the key (seed, stream)
 *     and the counter (n / 4, 0, 0, 0); the sample's 64-bit word is word n % 4 of the output;
 *   - uniform: (w >> 11) 2^-53 in [0, 1) (sp_uniform_of_bits);
 *   - normal: Wichura's AS241 of U = ((w >> 11) + 1/2) 2^-53, one word per normal, no rejection; its
 *     log is sp_portable_log (fdlibm's algorithm in basic operations), so every step is an exact
 *     integer operation or one correctly rounded IEEE 754 double operation (+ - * / sqrt), or frexp.
 * Platform independence (linux64, win64, aarch64 bit for bit) needs the products not fused into FMAs:
 * compile with -ffp-contract=off (the default of gcc in ISO mode -std=c99, spelled out by the build;
 * sp_noise.c also turns FP_CONTRACT off by pragma for clang and MSVC), and no -ffast-math. The 64 x 64 -> 128-bit products are computed from 32-bit halves (no __int128).
 * A white noise of intensity R sampled at Ts becomes independent samples of variance R / Ts.
 */
#ifndef SP_NOISE_H
#define SP_NOISE_H

#include <stdint.h>

#include "sp_errors.h"

/* Streams of one seed, as in noise.py. */
#define SP_ROAD_STREAM 0u    /* the random road rate w1 (seeded by road.seed), sample k at step k */
#define SP_SENSOR_STREAM 1u  /* the plant's two sensors: samples 2k (travel), 2k + 1 (body acceleration) */
#define SP_PREVIEW_STREAM 2u /* the look-ahead sensor's noise eta, sample k at step k */

/* A stream read in order. Its state is index (the count of samples drawn); block caches the words
 * of counter block_index (block_index = UINT64_MAX: none yet). */
typedef struct sp_generator {
    uint64_t key[2];      /* (seed, stream) */
    uint64_t index;       /* the next sample */
    uint64_t block_index;
    uint64_t block[4];
} sp_generator;

/* Philox4x64-10: out = the bijection of counter under key. */
void sp_philox4x64_10(const uint64_t counter[4], const uint64_t key[2], uint64_t out[4]);

/* (w >> 11) 2^-53, in [0, 1). */
double sp_uniform_of_bits(uint64_t w);

/* The standard normal of one word (AS241 of ((w >> 11) + 1/2) 2^-53), in [-8.2924, 8.2924]. */
double sp_normal_of_bits(uint64_t w);

/* Natural log of a positive normal double in basic operations (fdlibm's algorithm, ~1 ulp). */
double sp_portable_log(double x);

/* The generator of (seed, stream) at sample 0; SP_ERROR_NULL_ARGUMENT if generator is NULL. */
sp_status sp_generator_init(sp_generator *generator, uint64_t seed, unsigned stream);

/* Move to sample index (a restored position). */
void sp_generator_seek(sp_generator *generator, uint64_t index);

/* The next sample's 64 bits. */
uint64_t sp_generator_next(sp_generator *generator);

/* The next sample as a uniform in [0, 1). */
double sp_generator_uniform(sp_generator *generator);

/* The next sample as a standard normal (mean 0, variance 1). */
double sp_generator_standard_normal(sp_generator *generator);

#endif
