"""The random streams (suspension_preview/core/noise.py, native/src/sp_noise.c): Philox4x64-10 against the
Random123 known answers and numpy, C against Python bit for bit, AS241 against scipy's inverse normal,
and the samples' statistics.

Tolerances: the C core, the scalar Python path and the vectorized numpy path give the same bits (every
step is an integer operation, frexp, or one correctly rounded IEEE operation, with no fused
multiply-add), so those comparisons are exact. The normal is checked against scipy.special.ndtri to
2e-15 relative (AS241's ~1e-16 plus the rounding of both), the portable log against libm's to 1 ulp.
"""

import importlib.util
import math
import subprocess

import numpy as np
import pytest
import scipy.special
import scipy.stats

from suspension_preview.core import noise
from suspension_preview.fmi.native import STRICT_CFLAGS
from suspension_preview.core.noise import (PREVIEW_STREAM, ROAD_STREAM, SENSOR_STREAM, Stream, normal_of_bits,
                                      normals_of_bits, philox4x64, portable_log, raw_words, sample_bits,
                                      standard_normals, uniform_of_bits)

from helpers import ROOT, transform_words

M = 2**64 - 1
#: Random123's kat_vectors for philox4x64 10: (counter, key, output), the words as in the file.
KNOWN_ANSWERS = [
    ((0, 0, 0, 0), (0, 0),
     (0x16554d9eca36314c, 0xdb20fe9d672d0fdc, 0xd7e772cee186176b, 0x7e68b68aec7ba23b)),
    ((M, M, M, M), (M, M),
     (0x87b092c3013fe90b, 0x438c3c67be8d0224, 0x9cc7d7c69cd777b6, 0xa09caebf594f0ba0)),
    ((0x243f6a8885a308d3, 0x13198a2e03707344, 0xa4093822299f31d0, 0x082efa98ec4e6c89),
     (0x452821e638d01377, 0xbe5466cf34e90c6c),
     (0xa528f45403e61d95, 0x38c72dbd566e9788, 0xa5a1610e72fd18b5, 0x57bd43b5e52b7fe6)),
]


@pytest.fixture(scope="module")
def core(tmp_path_factory):
    """The native core and its shim (gcc -std=c99 -O2 -ffp-contract=off -Werror)."""
    spec = importlib.util.spec_from_file_location("native_core", ROOT / "native" / "shim" / "native_core.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.NativeCore(module.build(tmp_path_factory.mktemp("streams")))


@pytest.mark.parametrize("counter, key, expected", KNOWN_ANSWERS)
def test_philox_known_answers(core, counter, key, expected):
    """Python's and C's Philox4x64-10 give Random123's known answers; numpy's Philox, started one block
    before the counter, gives them as its first four words."""
    assert philox4x64(counter, key) == expected
    assert tuple(core.philox4x64_10(counter, key)) == expected
    before = (sum(c << (64 * i) for i, c in enumerate(counter)) - 1) % 2**256
    bits = np.random.Philox(key=np.array(key, dtype=np.uint64),
                            counter=np.array([(before >> (64 * i)) & M for i in range(4)], dtype=np.uint64))
    assert tuple(int(w) for w in bits.random_raw(4)) == expected


def test_sample_n_is_word_n_mod_4_of_block_n_div_4():
    """Sample n of (seed, stream) is word n % 4 of Philox of the counter (n // 4, 0, 0, 0) under the key
    (seed, stream); numpy's words from any start are the same."""
    seed, stream = 77, SENSOR_STREAM
    words = raw_words(seed, stream, 40, start=5)
    for n in range(5, 45):
        assert int(words[n - 5]) == sample_bits(seed, stream, n) == philox4x64((n // 4, 0, 0, 0), (seed, stream))[n % 4]


def test_uniform_is_numpys_53_bit_double():
    """uniform_of_bits is (w >> 11) 2^-53, numpy's Generator.random() of the same bit generator."""
    seed, stream = 5, PREVIEW_STREAM
    ours = [uniform_of_bits(int(w)) for w in raw_words(seed, stream, 1000)]
    bits = np.random.Philox(key=np.array([seed, stream], dtype=np.uint64), counter=np.full(4, M, dtype=np.uint64))
    assert ours == np.random.Generator(bits).random(1000).tolist()


def test_c_and_python_give_the_same_bits(core):
    """The same words give the same uniforms, normals and logs in C, scalar Python and numpy, bit for
    bit (10^5 seeded words and the transform's edges), and the C generator of (seed, stream) gives the
    normals of standard_normals and of Stream, from sample 0 and after a seek."""
    words = transform_words(100_000)
    vector = normals_of_bits(words.copy())
    assert np.array_equal(core.of_bits("normal", words).view(np.uint64), vector.view(np.uint64))
    scalar = np.array([normal_of_bits(int(w)) for w in words[:20_000]])
    assert np.array_equal(scalar.view(np.uint64), vector[:20_000].view(np.uint64))
    assert np.array_equal(core.of_bits("uniform", words), [uniform_of_bits(int(w)) for w in words])
    p = 0.5 - np.abs(((words >> np.uint64(11)).astype(float) - (2.0**52 - 0.5)) * 2.0**-53)
    logs = noise._log_into(p.copy(), np.empty_like(p))
    assert np.array_equal(core.of_bits("log", p.view(np.uint64)), logs)
    assert [portable_log(v) for v in p[:5000]] == logs[:5000].tolist()
    for seed, stream in ((0, ROAD_STREAM), (2**31 - 1, SENSOR_STREAM), (12345, PREVIEW_STREAM)):
        g = core.generator(seed, stream)
        try:
            expected = standard_normals(seed, stream, 3001)
            assert np.array_equal(g.normal(3001).view(np.uint64), expected.view(np.uint64))
            assert g.index == 3001
            g.index = 7
            assert np.array_equal(g.normal(9), expected[7:16])
        finally:
            g.close()
        python = Stream(seed, stream)
        assert python.normals(3001).tolist() == expected.tolist() and python.get_state()["index"] == 3001


_WIN64_PROGRAM = r"""
#include <stdio.h>
#include <string.h>
#include <inttypes.h>
#include "sp_noise.h"
int main(void)
{
    const uint64_t seeds[3] = {0, 12345, 2147483647};
    unsigned s;
    long i;
    for (s = 0; s < 3; ++s) {
        sp_generator g;
        sp_generator_init(&g, seeds[s], s);
        for (i = 0; i < 20000; ++i) {
            double z = sp_generator_standard_normal(&g);
            uint64_t bits;
            memcpy(&bits, &z, sizeof bits);
            printf("%016" PRIx64 "\n", bits);
        }
    }
    return 0;
}
"""


@pytest.mark.external
def test_win64_gives_the_same_bits(tmp_path):
    """sp_noise.c built for win64 (x86_64-w64-mingw32-gcc with the project's flags, STRICT_CFLAGS) and run under
    wine: 20000 normals of each stream of three seeds, bit for bit those of noise.py."""
    from helpers import need

    need("x86_64-w64-mingw32-gcc", "wine")
    (tmp_path / "streams.c").write_text(_WIN64_PROGRAM)
    exe = tmp_path / "streams.exe"
    subprocess.run(["x86_64-w64-mingw32-gcc", *STRICT_CFLAGS, "-I",
                    str(ROOT / "native" / "src"), str(tmp_path / "streams.c"), str(ROOT / "native" / "src" / "sp_noise.c"),
                    "-o", str(exe), "-lm"], check=True, capture_output=True)
    out = subprocess.run(["wine", str(exe)], capture_output=True, text=True, timeout=300, cwd=tmp_path).stdout
    words = [int(line, 16) for line in out.split()]
    expected = np.concatenate([standard_normals(seed, stream, 20000)
                               for stream, seed in enumerate((0, 12345, 2**31 - 1))]).view(np.uint64)
    assert words == expected.tolist()


def test_normal_is_the_inverse_normal_cdf():
    """z = Phi^-1((m + 1/2) 2^-53) within 2e-15 relative of scipy's ndtri, on 10^6 words and the edges
    (the outermost cells give -+8.2924), odd in the word's complement."""
    words = transform_words(1_000_000)
    z = normals_of_bits(words.copy())
    m = (words >> np.uint64(11)).astype(float)
    q = (m - (2.0**52 - 0.5)) * 2.0**-53            # U - 1/2, exactly
    p = 0.5 - np.abs(q)                             # min(U, 1 - U), exactly
    reference = np.where(q < 0.0, scipy.special.ndtri(p), -scipy.special.ndtri(p))
    assert np.max(np.abs(z - reference) / np.abs(reference)) <= 2e-15
    assert normal_of_bits(0) == -normal_of_bits(M) and normal_of_bits(0) == pytest.approx(-8.292361075813595, rel=1e-15)
    assert np.array_equal(normals_of_bits(~words), -z)


def test_portable_log_is_within_an_ulp_of_libm():
    """portable_log on [2^-54, 0.075] (what the normals need) differs from math.log by at most one ulp."""
    x = np.concatenate((np.random.default_rng(3).uniform(0.0, 0.075, 200_000) + 2.0**-54,
                        np.exp(np.random.default_rng(4).uniform(math.log(2.0**-54), math.log(0.075), 200_000))))
    ours = noise._log_into(x.copy(), np.empty_like(x))
    libm = np.array([math.log(v) for v in x])
    assert np.all(np.abs(ours - libm) <= np.spacing(np.abs(libm)))


def test_stream_reads_in_order_and_restarts_anywhere():
    """A Stream's state is its index: one drawn two at a time equals one drawn in a block, and a Stream
    started at index k continues the first one."""
    whole = standard_normals(9, SENSOR_STREAM, 200)
    a = Stream(9, SENSOR_STREAM)
    assert np.array_equal(np.concatenate([a.normals(2) for _ in range(100)]), whole)
    b = Stream(9, SENSOR_STREAM, index=37)
    assert b.normals(50).tolist() == whole[37:87].tolist()


# --- statistics -------------------------------------------------------------------------------
# Each check below is a two-sided 5-sigma bound (a correct generator exceeds one with probability
# 5.7e-7, under the normal approximation of its estimator); with the seeds fixed the outcome is fixed,
# and over the ~80 checks of the default tier a correct generator fails with probability below 5e-5.

FIVE = 5.0
COUNT = 1_000_000


def _check_moments(z, label):
    n = z.size
    assert abs(z.mean()) <= FIVE / math.sqrt(n), label                      # var of the mean: 1/n
    assert abs(z.var() - 1.0) <= FIVE * math.sqrt(2.0 / n), label            # var of s^2: 2/n
    assert abs(np.mean(z**4) - 3.0) <= FIVE * math.sqrt(96.0 / n), label     # var of the 4th moment: 96/n
    c = z - z.mean()
    denominator = np.dot(c, c)
    for lag in range(1, 11):                                                 # var of r_lag: 1/n
        assert abs(np.dot(c[:-lag], c[lag:]) / denominator) <= FIVE / math.sqrt(n), (label, lag)


def _ks_pvalue(z):
    """The Kolmogorov-Smirnov p-value of ``z`` against the standard normal: ``scipy.stats.kstest(z, "norm")``'s
    (two-sided, the exact distribution of D for n samples), with the normal cdf evaluated by scipy.special.ndtr,
    which norm.cdf calls, without its per-call machinery (2.5 times faster at 10^7 samples; equal to 1e-13)."""
    n = z.size
    cdf = scipy.special.ndtr(np.sort(z))
    above = np.arange(1, n + 1) / n
    d = max((above - cdf).max(), (cdf - (above - 1.0 / n)).max())
    return scipy.stats.kstwo.sf(d, n)


def test_the_ks_pvalue_is_scipys():
    for n, seed in ((1000, 3), (100_000, 4)):
        z = standard_normals(seed, ROAD_STREAM, n)
        assert _ks_pvalue(z) == pytest.approx(scipy.stats.kstest(z, "norm").pvalue, rel=1e-9)
    shifted = standard_normals(5, ROAD_STREAM, 100_000) + 0.02  # a biased generator is refused
    assert _ks_pvalue(shifted) < 1e-6


def _correlation_bound(n):
    return FIVE / math.sqrt(n)


def test_each_stream_has_the_moments_and_no_autocorrelation():
    """10^6 samples of each stream (seed 1): mean 0, variance 1, 4th moment 3, lag-1..10
    autocorrelation 0, each within 5 standard errors."""
    for stream in (ROAD_STREAM, SENSOR_STREAM, PREVIEW_STREAM):
        _check_moments(standard_normals(1, stream, COUNT), f"stream {stream}")


def test_streams_and_consecutive_seeds_are_uncorrelated():
    """Cross-correlations at lags -2..2 between the three streams of seed 1, between stream s of seeds
    1 and 2 (run i and i + 1 of a batch), and between the two sensors of one step, each within 5
    standard errors (1/sqrt(n) for independent samples)."""
    n = COUNT
    samples = {(seed, stream): standard_normals(seed, stream, n) for seed in (1, 2)
               for stream in (ROAD_STREAM, SENSOR_STREAM, PREVIEW_STREAM)}
    pairs = [((1, 0), (1, 1)), ((1, 0), (1, 2)), ((1, 1), (1, 2))] + [((1, s), (2, s)) for s in range(3)]
    for a, b in pairs:
        x, y = samples[a], samples[b]
        for lag in range(-2, 3):
            u, v = (x[lag:], y[:n - lag]) if lag >= 0 else (x[:n + lag], y[-lag:])
            assert abs(np.corrcoef(u, v)[0, 1]) <= _correlation_bound(u.size), (a, b, lag)
    sensors = samples[(1, SENSOR_STREAM)].reshape(-1, 2)
    assert abs(np.corrcoef(sensors[:, 0], sensors[:, 1])[0, 1]) <= _correlation_bound(sensors.shape[0])


@pytest.mark.stress
def test_stream_statistics_at_full_strength():
    """10^7 samples of each stream of seeds 0..2: the moments and autocorrelations above, a
    Kolmogorov-Smirnov p-value above 1e-6, the tail frequencies P(|z| > 3) and P(|z| > 4) within 5
    binomial standard errors, each of the top 53 bits of the words set half of the time (5 sigma), and
    the correlation of every pair of the nine series (their first 2 10^6 samples, to bound the memory)
    within 5 standard errors. Over its ~660 checks a correct generator fails with probability below 4e-4."""
    n = 10_000_000
    series = {}
    for seed in range(3):
        for stream in (ROAD_STREAM, SENSOR_STREAM, PREVIEW_STREAM):
            z = standard_normals(seed, stream, n)
            _check_moments(z, (seed, stream))
            assert _ks_pvalue(z) > 1e-6
            for level in (3.0, 4.0):
                expected = 2.0 * scipy.stats.norm.sf(level)
                observed = np.mean(np.abs(z) > level)
                assert abs(observed - expected) <= FIVE * math.sqrt(expected * (1 - expected) / n), (seed, level)
            words = raw_words(seed, stream, n) >> np.uint64(11)
            for bit in range(53):
                ones = np.count_nonzero(words & np.uint64(1 << bit))
                assert abs(ones / n - 0.5) <= FIVE * 0.5 / math.sqrt(n), (seed, stream, bit)
            series[seed, stream] = z[:2_000_000].copy()
    keys = list(series)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            assert abs(np.corrcoef(series[a], series[b])[0, 1]) <= _correlation_bound(2_000_000), (a, b)
