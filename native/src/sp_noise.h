/* Seeded random streams of the native core (the counterpart of noise.py).
 *
 * The C core cannot reproduce numpy's streams, so it has its own, defined here bit for bit:
 *   - uniform bits: xoshiro256** (Blackman and Vigna, 2018), 256-bit state, period 2^256 - 1;
 *   - seeding: the four state words are the first four outputs of splitmix64 started at `seed`,
 *     then the state is advanced by `stream` calls of the xoshiro256** jump function (2^128 steps
 *     each), so the streams of one seed are non-overlapping blocks of one sequence;
 *   - uniforms: the top 53 bits of an output times 2^-53, in [0, 1);
 *   - normals: Marsaglia's polar method on u, v = 2 U - 1 (rejecting s = u^2 + v^2 >= 1 or s = 0),
 *     both values of a pair used in turn (the second is kept in the generator).
 * Platform independence (linux64 and win64 equal to far better than 1e-12): the state, the
 * seeding, the jumps and the uniforms are exact integer or power-of-two arithmetic; the
 * accept/reject test uses u*u + v*v, correctly rounded IEEE operations on exactly representable
 * values, so both platforms accept the same pairs (this needs the products not fused into FMAs:
 * compile with -ffp-contract=off, the default of gcc in ISO mode -std=c99, and no -ffast-math);
 * only the final factor sqrt(-2 log(s) / s) goes through libm, whose log is accurate to an ulp or
 * two on both (sqrt is correctly rounded by IEEE 754), i.e. ~1e-15 relative.
 * A white noise of intensity R sampled at Ts becomes independent samples of variance R / Ts.
 */
#ifndef SP_NOISE_H
#define SP_NOISE_H

#include <stdint.h>

#include "sp_errors.h"

/* Streams of one seed, as in noise.py. */
#define SP_ROAD_STREAM 0u    /* the random road rate w1 (seeded by road.seed) */
#define SP_SENSOR_STREAM 1u  /* the plant's two sensors, [suspension travel, body acceleration] per step */
#define SP_PREVIEW_STREAM 2u /* the look-ahead sensor's noise eta */
/* Largest stream number (each costs one jump, 256 steps, at seeding). */
#define SP_MAX_STREAM 1023u

typedef struct sp_generator {
    uint64_t s[4];   /* xoshiro256** state */
    double spare;    /* the second normal of the last polar pair */
    int has_spare;   /* 1 if spare is unused */
} sp_generator;

/* One splitmix64 step: advances *state and returns the mixed output. */
uint64_t sp_splitmix64(uint64_t *state);

/* Seed the generator of (seed, stream); SP_ERROR_SIZE if stream > SP_MAX_STREAM. */
sp_status sp_generator_init(sp_generator *generator, uint64_t seed, unsigned stream);

/* Next 64 uniform bits. */
uint64_t sp_generator_next(sp_generator *generator);

/* Advance by 2^128 outputs (the reference jump polynomial); drops a kept spare normal. */
void sp_generator_jump(sp_generator *generator);

/* Uniform in [0, 1) with 53 random bits. */
double sp_generator_uniform(sp_generator *generator);

/* Standard normal (mean 0, variance 1). */
double sp_generator_standard_normal(sp_generator *generator);

#endif
