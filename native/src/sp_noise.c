#include "sp_noise.h"

#include <math.h>

static uint64_t rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

uint64_t sp_splitmix64(uint64_t *state)
{
    uint64_t z = (*state += UINT64_C(0x9e3779b97f4a7c15));
    z = (z ^ (z >> 30)) * UINT64_C(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94d049bb133111eb);
    return z ^ (z >> 31);
}

uint64_t sp_generator_next(sp_generator *g)
{
    uint64_t *s = g->s;
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

void sp_generator_jump(sp_generator *g)
{
    static const uint64_t JUMP[4] = {UINT64_C(0x180ec6d33cfd0aba), UINT64_C(0xd5a61266f0c9392c),
                                     UINT64_C(0xa9582618e03fc9aa), UINT64_C(0x39abdc4529b1661c)};
    uint64_t s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    int i, b;
    for (i = 0; i < 4; ++i) {
        for (b = 0; b < 64; ++b) {
            if (JUMP[i] & (UINT64_C(1) << b)) {
                s0 ^= g->s[0];
                s1 ^= g->s[1];
                s2 ^= g->s[2];
                s3 ^= g->s[3];
            }
            sp_generator_next(g);
        }
    }
    g->s[0] = s0;
    g->s[1] = s1;
    g->s[2] = s2;
    g->s[3] = s3;
    g->has_spare = 0;
    g->spare = 0.0;
}

sp_status sp_generator_init(sp_generator *g, uint64_t seed, unsigned stream)
{
    uint64_t state = seed;
    unsigned j;
    if (g == NULL) {
        return SP_ERROR_NULL_ARGUMENT;
    }
    if (stream > SP_MAX_STREAM) {
        return SP_ERROR_SIZE;
    }
    g->s[0] = sp_splitmix64(&state);
    g->s[1] = sp_splitmix64(&state);
    g->s[2] = sp_splitmix64(&state);
    g->s[3] = sp_splitmix64(&state);
    g->has_spare = 0;
    g->spare = 0.0;
    for (j = 0; j < stream; ++j) {
        sp_generator_jump(g);
    }
    return SP_OK;
}

double sp_generator_uniform(sp_generator *g)
{
    return (double)(sp_generator_next(g) >> 11) * 0x1.0p-53;
}

double sp_generator_standard_normal(sp_generator *g)
{
    double u, v, s, factor;
    if (g->has_spare) {
        g->has_spare = 0;
        return g->spare;
    }
    do {
        u = 2.0 * sp_generator_uniform(g) - 1.0;
        v = 2.0 * sp_generator_uniform(g) - 1.0;
        s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    factor = sqrt(-2.0 * log(s) / s);
    g->spare = v * factor;
    g->has_spare = 1;
    return u * factor;
}
