"""The batched draws in compiled code (suspension_preview/core/noise_batch.c, noise.compiled_normals): its
words and its transform against numpy's and the scalar definition, its cache key and its fallback to
numpy.

Tolerance: none; the compiled draws, numpy's and the scalar ones give the same bits (each step an
integer operation or one correctly rounded IEEE operation, no fused multiply-add).
"""

import ctypes
import hashlib

import numpy as np
import pytest

from suspension_preview.common import clib
from suspension_preview.common.errors import ParameterError
from suspension_preview.core import noise
from suspension_preview.fmi.native import CORE_DIR, STRICT_CFLAGS
from suspension_preview.core.noise import (PREVIEW_STREAM, ROAD_STREAM, SENSOR_STREAM, normal_of_bits, normals_of_bits,
                                      standard_normals, standard_normals_of_seeds)

from helpers import transform_words


def bits_of(array):
    return np.ascontiguousarray(array).view(np.uint64)


@pytest.mark.parametrize("count", [1, 7, 512, 513, 100_000])  # within a block of 512, one, one and a word, many
def test_the_compiled_transform_gives_numpys_and_the_scalar_bits(count):
    assert noise.compiled_normals() is not None  # gcc is there (the test tier's requirement)
    transform = ctypes.CDLL(str(clib.library_path(noise.BATCH_SOURCE, noise.batch_cflags()))).sp_normals_of_bits
    transform.argtypes, transform.restype = (ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p), None
    words = transform_words(100_000)[:count]  # the transform's edges first
    ours = np.full(count, np.nan)
    transform(words.ctypes.data, count, ours.ctypes.data)
    assert np.array_equal(bits_of(ours), bits_of(normals_of_bits(words.copy())))
    assert np.array_equal(bits_of(ours[:5000]), bits_of([normal_of_bits(int(w)) for w in words[:5000]]))
    tails = np.abs(ours) > 1.4395  # |q| > 0.425: U < 0.075 or U > 0.925
    assert tails.any() and (count == 1 or not tails.all())  # both of AS241's regions where there are two words


@pytest.mark.parametrize("stream", [ROAD_STREAM, SENSOR_STREAM, PREVIEW_STREAM])
@pytest.mark.parametrize("start", [0, 3, 5, 2**40 + 1])
@pytest.mark.parametrize("count", [1, 1001])  # a block of 512 words and a part
def test_the_batched_draws_are_numpys_bit_for_bit(stream, start, count, monkeypatch):
    seeds = [0, 1, 17, 2**31 - 1]
    assert noise.compiled_normals() is not None
    ours = standard_normals_of_seeds(seeds, stream, count, start)
    one = standard_normals(17, stream, count, start)
    monkeypatch.setattr(noise, "_COMPILED", [None])  # numpy draws them
    assert np.array_equal(bits_of(ours), bits_of(standard_normals_of_seeds(seeds, stream, count, start)))
    assert np.array_equal(bits_of(one), bits_of(ours[2]))


def test_the_cached_library_follows_the_native_core_it_includes():
    digest = hashlib.sha256(b"".join((CORE_DIR / name).read_bytes() for name in noise.CORE_FILES)).hexdigest()
    flags = noise.batch_cflags()
    assert f"-DSP_NOISE_DIGEST={digest[:16]}" in flags and f"-I{CORE_DIR}" in flags
    assert flags[:len(STRICT_CFLAGS)] == STRICT_CFLAGS  # no fused multiply-add among them
    assert '#include "sp_noise.c"' in noise.BATCH_SOURCE.read_text()


def test_without_a_compiler_the_draws_say_so_once_and_numpy_makes_them(tmp_path, monkeypatch, capsys):
    expected = standard_normals_of_seeds([3, 4], SENSOR_STREAM, 300)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(clib, "COMPILER", "no-such-compiler")
    monkeypatch.setattr(clib, "_LOADED", {})
    monkeypatch.setattr(noise, "_COMPILED", [])
    ours = [standard_normals_of_seeds([3, 4], SENSOR_STREAM, 300) for _ in range(2)]
    assert capsys.readouterr().err == ("suspension-preview: the compiled sampler is unavailable "
                                       "(no-such-compiler is not on PATH); numpy draws the samples\n")
    assert noise._COMPILED == [None]
    assert all(np.array_equal(bits_of(z), bits_of(expected)) for z in ours)


def test_a_bad_start_is_named():
    with pytest.raises(ParameterError, match=r"^start must be an integer within 0\.\.4611686018427387894, got -1$"):
        standard_normals_of_seeds([1], ROAD_STREAM, 10, -1)


def test_a_copy_of_the_package_without_the_native_sources_draws_in_numpy_without_a_word(monkeypatch, capsys):
    """As in an FMU, which bundles the package without native/: no compiler run, nothing on stderr."""
    expected = standard_normals_of_seeds([3, 4], PREVIEW_STREAM, 300)

    monkeypatch.setattr(clib, "native_dir", lambda: None)  # no native/ beside the package
    monkeypatch.setattr(noise, "_COMPILED", [])
    ours = standard_normals_of_seeds([3, 4], PREVIEW_STREAM, 300)
    assert noise._COMPILED == [None] and capsys.readouterr().err == ""
    assert np.array_equal(bits_of(ours), bits_of(expected))
