"""Seeded random streams: one definition for the batched simulator and both FMU families.

A white noise of intensity R (two-sided, ``E[n(t) n(s)] = R delta(t - s)``) sampled at Ts becomes
independent samples of variance ``R / Ts``: each is ``sqrt(R / Ts)`` times a standard normal of a
stream. A stream is named by a seed (a whole number 0 .. 2^31 - 1) and a stream number:

* :data:`ROAD_STREAM` (0) of ``road.seed``: the random road rate w1(k), sample k;
* :data:`SENSOR_STREAM` (1) of ``noise.seed``: the plant's two sensors, sample 2k the suspension
  travel's and sample 2k + 1 the body acceleration's noise at step k;
* :data:`PREVIEW_STREAM` (2) of ``noise.seed``: the look-ahead sensor's eta(k), sample k.

Sample n of stream (seed, stream) is a pure function of (seed, stream, n), defined bit for bit
(``native/src/sp_noise.c`` is the same definition in C; ``docs/random_streams.md`` explains it):

1. **Bits.** Philox4x64-10 (Salmon, Moraes, Dror and Shaw, 2011, the Random123 reference), a keyed
   bijection of 256-bit counters, with the key ``(seed, stream)`` (two 64-bit words) and the counter
   ``(n div 4, 0, 0, 0)``; the sample's 64-bit word ``w`` is word ``n mod 4`` of the output.
   (numpy's ``Philox(key=[seed, stream])`` started before counter 0 gives the same words in order.)
2. **Uniform.** ``m = w >> 11`` (the top 53 bits); the uniform is ``U = (m + 1/2) 2^-53`` in
   (0, 1), never 0 or 1. (:func:`uniform_of_bits`, ``m 2^-53`` in [0, 1), is numpy's ``random()``.)
3. **Normal.** ``z = Phi^-1(U)`` by Wichura's AS241 (PPND16, 1988, relative accuracy ~1e-16), one
   word per normal, no rejection. ``q = U - 1/2 = (m - (2^52 - 1/2)) 2^-53`` is computed exactly; if
   ``|q| <= 0.425`` then ``z = q A(r) / B(r)``, ``r = 0.180625 - q^2``; otherwise ``p = 1/2 - |q|``
   (exact), ``s = sqrt(-log p)``, and ``z = +-C(s - 1.6) / D(s - 1.6)`` when ``p >= exp(-25)``
   (the double ``0x1.e8a37a45fc32ep-37``: AS241's ``s <= 5``, decided on the exact p), else
   ``+-E(s - 5) / F(s - 5)``, the sign of q. The polynomials are evaluated by Horner's rule, highest coefficient first, the
   quotient as ``(q * A) / B``. ``log`` is :func:`portable_log`, fdlibm's algorithm written out in
   basic operations, so no step goes through a platform's libm: every operation is one IEEE 754
   double operation (+, -, *, /, sqrt, correctly rounded) or exact (frexp, the integer steps).
   The C sources are compiled with ``-ffp-contract=off`` (no fused multiply-add), so C, this
   module's scalar functions and its vectorized ones give the same bits on linux64, win64 and
   aarch64.

The extreme normals are ``+-8.2924`` (``U = 2^-54``, the outermost cell); 53 bits is the resolution.

The batched draws (:func:`standard_normals_of_seeds`, :func:`standard_normals`) are made in compiled
code (``noise_batch.c``, :func:`compiled_normals`: ``sp_noise.c``'s definition included, Philox's rounds
with the compiler's 128-bit products, AS241's central branch vectorized), compiled with gcc at first
use into the per-user cache without a word on stderr; where it cannot be, one line on stderr says why,
once per process, and numpy draws them (numpy's Philox, :func:`normals_of_bits`): the same bits either
way.
"""

import hashlib
import math
import sys
from ctypes import c_int64, c_uint64, c_void_p
from pathlib import Path

import numpy as np

from ..common import clib
from ..common.clib import STRICT_CFLAGS
from ..common.errors import ParameterError, check_count, check_record, check_seed, shown

#: Stream of the random road rate w1 (seeded by ``road.seed``).
ROAD_STREAM = 0
#: Stream of the plant's two sensors, [suspension travel, body acceleration] per step (``noise.seed``).
SENSOR_STREAM = 1
#: Stream of the look-ahead sensor's noise eta (``noise.seed``).
PREVIEW_STREAM = 2

#: Largest sample index a stream serves (2^62: far beyond any run, within a signed 64-bit count).
MAX_INDEX = 2**62

_MASK = (1 << 64) - 1
#: Philox4x64's multipliers and Weyl key increments (Random123).
PHILOX_M = (0xD2E7470EE14C6C93, 0xCA5A826395121157)
PHILOX_W = (0x9E3779B97F4A7C15, 0xBB67AE8584CAA73B)
PHILOX_ROUNDS = 10

# AS241 PPND16 (Wichura 1988): numerators a, c, e (degree 7, a0 first) and denominators b, d, f
# (b0 = d0 = f0 = 1).
_A = (3.3871328727963666080e0, 1.3314166789178437745e+2, 1.9715909503065514427e+3, 1.3731693765509461125e+4,
      4.5921953931549871457e+4, 6.7265770927008700853e+4, 3.3430575583588128105e+4, 2.5090809287301226727e+3)
_B = (1.0, 4.2313330701600911252e+1, 6.8718700749205790830e+2, 5.3941960214247511077e+3,
      2.1213794301586595867e+4, 3.9307895800092710610e+4, 2.8729085735721942674e+4, 5.2264952788528545610e+3)
_C = (1.42343711074968357734e0, 4.63033784615654529590e0, 5.76949722146069140550e0, 3.64784832476320460504e0,
      1.27045825245236838258e0, 2.41780725177450611770e-1, 2.27238449892691845833e-2, 7.74545014278341407640e-4)
_D = (1.0, 2.05319162663775882187e0, 1.67638483018380384940e0, 6.89767334985100004550e-1,
      1.48103976427480074590e-1, 1.51986665636164571966e-2, 5.47593808499534494600e-4, 1.05075007164441684324e-9)
_E = (6.65790464350110377720e0, 5.46378491116411436990e0, 1.78482653991729133580e0, 2.96560571828504891230e-1,
      2.65321895265761230930e-2, 1.24266094738807843860e-3, 2.71155556874348757815e-5, 2.01033439929228813265e-7)
_F = (1.0, 5.99832206555887937690e-1, 1.36929880922735805310e-1, 1.48753612908506148525e-2,
      7.86869131145613259100e-4, 1.84631831751005468180e-5, 1.42151175831644588870e-7, 2.04426310338993978564e-15)
#: ``2^52 - 1/2``: ``(w >> 11) - HALF_OFFSET`` is ``(U - 1/2) 2^53``, exactly.
_HALF_OFFSET = 4503599627370495.5
_SPLIT = 0.425
_CENTRAL = 0.180625
_TAIL = float.fromhex("0x1.e8a37a45fc32ep-37")  # exp(-25) rounded

# fdlibm's log (e_log.c): ln 2 in two parts (the high part has 32 trailing zero bits) and Lg1..Lg7.
_LN2_HI = float.fromhex("0x1.62e42fee00000p-1")
_LN2_LO = float.fromhex("0x1.a39ef35793c76p-33")
_LG = (float.fromhex("0x1.5555555555593p-1"), float.fromhex("0x1.999999997fa04p-2"),
       float.fromhex("0x1.2492494229359p-2"), float.fromhex("0x1.c71c51d8e78afp-3"),
       float.fromhex("0x1.7466496cb03dep-3"), float.fromhex("0x1.39a09d078c69fp-3"),
       float.fromhex("0x1.2f112df3e5244p-3"))
_SQRT_HALF = float.fromhex("0x1.6a09e667f3bcdp-1")

#: Words drawn and transformed at a time by the vectorized functions (cache-sized).
_CHUNK = 32768


def philox4x64(counter, key, rounds=PHILOX_ROUNDS):
    """Philox4x64-``rounds`` of ``counter`` (four 64-bit words) under ``key`` (two), as four ints."""
    c0, c1, c2, c3 = (int(v) & _MASK for v in counter)
    k0, k1 = (int(v) & _MASK for v in key)
    for i in range(rounds):
        if i:
            k0, k1 = (k0 + PHILOX_W[0]) & _MASK, (k1 + PHILOX_W[1]) & _MASK
        p0, p1 = PHILOX_M[0] * c0, PHILOX_M[1] * c2
        c0, c1, c2, c3 = (p1 >> 64) ^ c1 ^ k0, p1 & _MASK, (p0 >> 64) ^ c3 ^ k1, p0 & _MASK
    return c0, c1, c2, c3


def stream_key(seed, stream):
    """The Philox key of a stream: ``(seed, stream)``."""
    return check_seed("seed", seed), check_count("stream", stream, 0, _MASK)


def sample_bits(seed, stream, index):
    """The 64-bit word of sample ``index`` of stream ``(seed, stream)``."""
    return philox4x64((index >> 2, 0, 0, 0), stream_key(seed, stream))[index & 3]


def uniform_of_bits(word):
    """``(word >> 11) 2^-53``: a uniform in [0, 1) with 53 random bits."""
    return (word >> 11) * 2.0**-53


def portable_log(x):
    """Natural log of a positive normal double by fdlibm's algorithm in basic IEEE operations only
    (accurate to about 1 ulp; the same bits in C, Python and numpy). The normals need it on
    [2^-54, 0.075]."""
    m, k = math.frexp(x)  # x = m 2^k, 0.5 <= m < 1, exact
    if m < _SQRT_HALF:
        m, k = m * 2.0, k - 1
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG[1] + w * (_LG[3] + w * _LG[5]))
    t2 = z * (_LG[0] + w * (_LG[2] + w * (_LG[4] + w * _LG[6])))
    r = t2 + t1
    hfsq = 0.5 * f * f
    dk = float(k)
    return dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f)


def _horner(coefficients, r):
    value = coefficients[7]
    for c in coefficients[6::-1]:
        value = value * r + c
    return value


def normal_of_bits(word):
    """The standard normal of one 64-bit word: AS241's ``Phi^-1((m + 1/2) 2^-53)``, ``m = word >> 11``."""
    q = ((word >> 11) - _HALF_OFFSET) * 2.0**-53
    if abs(q) <= _SPLIT:
        r = _CENTRAL - q * q
        return (q * _horner(_A, r)) / _horner(_B, r)
    p = 0.5 - abs(q)
    s = math.sqrt(-portable_log(p))
    if p >= _TAIL:
        r = s - 1.6
        value = _horner(_C, r) / _horner(_D, r)
    else:
        r = s - 5.0
        value = _horner(_E, r) / _horner(_F, r)
    return -value if q < 0.0 else value


class Stream:
    """One stream read in order, one sample at a time (the FMUs' generator): sample ``index`` next.

    Its whole state is ``index``, the count of samples drawn; the words come from
    :func:`philox4x64`, one block of four at a time.
    """

    def __init__(self, seed, stream, index=0):
        self.key = stream_key(seed, stream)
        self.stream = stream
        self.index = index
        self._block, self._words = -1, None

    def bits(self):
        """The next sample's 64-bit word."""
        block = self.index >> 2
        if block != self._block:
            self._block, self._words = block, philox4x64((block, 0, 0, 0), self.key)
        word = self._words[self.index & 3]
        self.index += 1
        return word

    def normal(self):
        """The next standard normal."""
        return normal_of_bits(self.bits())

    def normals(self, count):
        """The next ``count`` standard normals, shape (count,)."""
        return np.array([self.normal() for _ in range(count)])

    def get_state(self):
        """The stream's position as plain data: ``{"stream": number, "index": next sample}``."""
        return {"stream": self.stream, "index": self.index}


#: The counter of numpy's Philox before block 0 (all ones), and a buffer it discards (buffer_pos 4).
_BEFORE_FIRST = np.full(4, _MASK, dtype=np.uint64)
_BEFORE_FIRST.setflags(write=False)


def raw_words(seed, stream, count, start=0, bits=None):
    """Words of samples ``start .. start+count-1`` of a stream, uint64 array (count,), in one call
    of numpy's Philox (the same words as :func:`sample_bits`). ``bits``: a ``numpy.random.Philox``
    to reuse (its state is set; making one costs more than drawing a few thousand words)."""
    counter = (start // 4 - 1) % 2**256  # numpy's Philox steps its counter before each block
    bits = np.random.Philox(0) if bits is None else bits
    bits.state = {"bit_generator": "Philox",
                  "state": {"counter": _BEFORE_FIRST if start < 4 else
                            np.array([(counter >> (64 * i)) & _MASK for i in range(4)], dtype=np.uint64),
                            "key": np.array(stream_key(seed, stream), dtype=np.uint64)},
                  "buffer": _BEFORE_FIRST, "buffer_pos": 4, "has_uint32": 0, "uinteger": 0}
    return bits.random_raw(count + start % 4)[start % 4:]


def _log_into(x, out):
    """:func:`portable_log` of the array ``x`` into ``out``, in the same operations (x may be overwritten)."""
    f, k = np.frexp(x)
    low = f < _SQRT_HALF
    f += f * low                   # m * 2 where m < sqrt(1/2), exact
    dk = k.astype(float)
    dk -= low                      # k - 1 there
    f -= 1.0                       # f = m - 1
    s = f + 2.0
    np.divide(f, s, out=s)         # s = f / (2 + f)
    z = s * s
    w = z * z
    t1 = w * _LG[5]
    t1 += _LG[3]
    t1 *= w
    t1 += _LG[1]
    t1 *= w
    t2 = w * _LG[6]
    t2 += _LG[4]
    t2 *= w
    t2 += _LG[2]
    t2 *= w
    t2 += _LG[0]
    t2 *= z
    t2 += t1                       # r
    hfsq = np.multiply(f, 0.5, out=z)  # 0.5 * f * f
    hfsq *= f
    t2 += hfsq                     # hfsq + r
    t2 *= s                        # s * (hfsq + r)
    np.multiply(dk, _LN2_LO, out=w)
    t2 += w                        # s * (hfsq + r) + dk ln2_lo
    np.subtract(hfsq, t2, out=t2)  # hfsq - (...)
    t2 -= f
    np.multiply(dk, _LN2_HI, out=out)
    out -= t2
    return out


#: AS241's central numerator and denominator coefficients, highest first, as the columns of a (2, 8)
#: array: the two polynomials of a chunk are evaluated side by side, by Horner's rule.
_AB = np.array([_A[::-1], _B[::-1]])


def normals_of_bits(words, out=None):
    """:func:`normal_of_bits` of every word of a uint64 array (which it overwrites), as float64, a
    cache-sized chunk at a time."""
    words = words.reshape(-1)
    out = np.empty(words.shape) if out is None else out.reshape(-1)
    size = min(_CHUNK, words.size)
    r, polynomials = np.empty(size), np.empty((2, size))
    np.right_shift(words, 11, out=words)
    for start in range(0, words.size, _CHUNK):
        m = words[start:start + _CHUNK]
        k = m.size
        q = out[start:start + k]
        q[...] = m                          # below 2^53: exact
        q -= _HALF_OFFSET
        q *= 2.0**-53                       # U - 1/2, exact
        rk, ab = r[:k], polynomials[:, :k]
        np.multiply(q, q, out=rk)
        np.subtract(_CENTRAL, rk, out=rk)   # 0.180625 - q q
        np.multiply(rk, _AB[:, :1], out=ab)
        for j in range(1, 7):
            ab += _AB[:, j:j + 1]
            ab *= rk
        ab += _AB[:, 7:]
        tails = np.flatnonzero(np.abs(q) > _SPLIT)
        q_tails = q[tails]
        np.multiply(q, ab[0], out=ab[0])    # q A(r)
        np.divide(ab[0], ab[1], out=q)      # (q A(r)) / B(r)
        if tails.size:
            q[tails] = _tail_normals(q_tails)
    return out


#: AS241's tail polynomials C, D (p >= exp(-25)) and E, F (below), highest first, as :data:`_AB`.
_CD = np.array([_C[::-1], _D[::-1]])
_EF = np.array([_E[::-1], _F[::-1]])


def _rational(coefficients, r):
    """``P(r) / Q(r)`` of the two rows of ``coefficients`` (highest first), by Horner's rule."""
    pq = np.multiply(r, coefficients[:, :1])
    for j in range(1, 7):
        pq += coefficients[:, j:j + 1]
        pq *= r
    pq += coefficients[:, 7:]
    return np.divide(pq[0], pq[1], out=pq[0])


def _tail_normals(q):
    """The normals of the words with ``|q| > 0.425``, from their q."""
    p = np.abs(q)
    np.subtract(0.5, p, out=p)          # p = 1/2 - |q|, exact
    s = _log_into(p.copy(), np.empty_like(p))
    np.negative(s, out=s)
    np.sqrt(s, out=s)                   # s = sqrt(-log p)
    far = np.flatnonzero(p < _TAIL)     # rare: about 3e-11 of all samples
    value = _rational(_CD, s - 1.6)
    if far.size:
        value[far] = _rational(_EF, s[far] - 5.0)
    return np.copysign(value, q, out=value)  # value > 0: exactly -value where q < 0


def standard_normals(seed, stream, count, start=0, out=None):
    """Standard normals of samples ``start .. start+count-1`` of a stream, shape (count,): the same
    bits as :class:`Stream`, drawn in one call and transformed a cache-sized chunk at a time."""
    return standard_normals_of_seeds([seed], stream, count, start, None if out is None else out.reshape(1, -1))[0]


def standard_normals_of_seeds(seeds, stream, count, start=0, out=None):
    """:func:`standard_normals` of each seed, shape (len(seeds), count) (``out`` if given, C-contiguous):
    in one compiled call (:func:`compiled_normals`), or in numpy: the words of every seed drawn first,
    one call each, then transformed together (:func:`normals_of_bits`)."""
    out = np.empty((len(seeds), count)) if out is None else out
    draw = compiled_normals() if out.size and out.dtype == np.float64 and out.flags.c_contiguous else None
    if draw is not None:
        keys = np.array([stream_key(seed, stream)[0] for seed in seeds], dtype=np.uint64)
        start = check_count("start", start, 0, MAX_INDEX - check_count("count", count, 0, MAX_INDEX))
        draw(keys.ctypes.data, len(seeds), stream_key(0, stream)[1], count, start, out.ctypes.data)
        return out
    words, bits = np.empty((len(seeds), count), dtype=np.uint64), np.random.Philox(0)
    for i, seed in enumerate(seeds):
        words[i] = raw_words(seed, stream, count, start, bits)
    normals_of_bits(words, out)
    return out


#: The C file of the compiled draws; it includes the native core's ``sp_noise.c``.
BATCH_SOURCE = Path(__file__).with_name("noise_batch.c")
#: The native core's files ``noise_batch.c`` is built from (their digest is part of its flags, so that
#: the cached library follows them).
CORE_FILES = ("sp_noise.c", "sp_noise.h", "sp_errors.h")
_COMPILED = []  # the compiled draws (or None), once looked up
_SP_NORMALS_OF_SEEDS = ((c_void_p, c_int64, c_uint64, c_int64, c_int64, c_void_p), None)


def batch_cflags():
    """The flags ``noise_batch.c`` is compiled with: the project's strict C flags (no fused multiply-add),
    -O3, the native core's folder and the digest of its :data:`CORE_FILES`; None without the native sources
    (:func:`~.clib.native_dir`: the copy of the package an FMU bundles)."""
    native = clib.native_dir()
    if native is None:
        return None
    core = native / "src"
    digest = hashlib.sha256(b"".join((core / name).read_bytes() for name in CORE_FILES)).hexdigest()[:16]
    return (*STRICT_CFLAGS, "-O3", "-fPIC", "-shared", f"-I{core}", f"-DSP_NOISE_DIGEST={digest}")


def compiled_normals():
    """The compiled ``sp_normals_of_seeds(seeds, runs, stream, count, start, out)`` (the normals of
    samples ``start .. start + count - 1`` of stream ``(seeds[i], stream)`` into row i of ``out``, runs x
    count), or None where it cannot be had: the reason said on stderr once per process, but in an FMU's
    copy of the package (no native sources beside it), which draws in numpy without a word."""
    if not _COMPILED:
        try:
            flags = batch_cflags()
        except OSError as exc:
            print(f"suspension-preview: the compiled sampler is unavailable ({exc}); numpy draws the samples",
                  file=sys.stderr, flush=True)
            _COMPILED.append(None)
        else:  # no flags: the copy of the package an FMU bundles (no native sources), numpy draws
            _COMPILED.append(None if flags is None else
                             clib.compiled(BATCH_SOURCE, flags, "sp_normals_of_seeds", _SP_NORMALS_OF_SEEDS,
                                           "the compiled sampler", "numpy draws the samples"))
    return _COMPILED[0]


def check_generator_state(name, state, stream, index):
    """Return ``state`` if it is the :meth:`Stream.get_state` of ``stream`` at sample ``index`` (the
    position the saved step count implies), else raise
    :class:`~suspension_preview.common.errors.ParameterError` naming the field."""
    check_record(name, state, ("stream", "index"))
    if check_count(f"{name}.stream", state["stream"], 0, _MASK) != stream:
        raise ParameterError(f"{name}.stream must be {stream}, got {shown(state['stream'])}")
    if check_count(f"{name}.index", state["index"], 0, MAX_INDEX) != index:
        raise ParameterError(f"{name}.index must be {index} (the sample after the saved step's), "
                             f"got {shown(state['index'])}")
    return state
