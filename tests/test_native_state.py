"""The native FMUs' state blobs: the format-2 header (magic, version, length, CRC-32, GUID), every
restored field checked against the instance's design before anything changes (a refused blob is
fmi2Error with the field named, and the instance steps on as an untouched twin does), and a fuzz
driver in C built with AddressSanitizer and UndefinedBehaviorSanitizer over random FMI call
sequences with mutated state blobs.

The targeted tests find each field in a serialized state by the values it takes over several steps
(a ring head runs through 0, 1, .., a step count counts), not by its offset, so they read any
layout; when the blob has a checksum it is made valid again, so the field's own check refuses it.
"""

import os
import re
import subprocess
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from suspension_preview.fmi import native

from helpers import initialized, need, outputs, random_step

FUZZ_SOURCE = Path(__file__).resolve().parent / "native_fuzz" / "fuzz_fmi.c"
SANITIZERS = ("-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
MAGIC = b"SPSTATE\0"
INT64_MAX = 2**63 - 1
FMI2_ERROR = 3


# --- the fuzz driver ----------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def fuzzers(tmp_path_factory):
    """FMU name -> the fuzz driver linked with that FMU's sources, built with the package's flags
    (native.CFLAGS) plus the sanitizers; and the resource URI with the profiles it names."""
    need("gcc")
    root = tmp_path_factory.mktemp("fuzz")
    resources = root / "resources"
    resources.mkdir()
    (resources / "profile.csv").write_text("distance,height\n0,0\n500,0.05\n1000,-0.05\n3000,0\n")
    (resources / "short.csv").write_text("0,0\n0.5,0.01\n")
    digest = native.sources_digest()

    def build(fmu):
        sources = root / f"sources_{fmu}"
        native.write_sources(fmu, sources, native.guid_of(fmu, digest))
        exe = root / f"fuzz_{fmu}"
        cmd = ["gcc", *native.CFLAGS, *SANITIZERS, "-I", str(sources), *sorted(map(str, sources.glob("*.c"))),
               str(FUZZ_SOURCE), "-o", str(exe), "-lm"]
        result = subprocess.run(cmd, capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        return fmu, exe
    with ThreadPoolExecutor(max_workers=3) as pool:
        return dict(pool.map(build, native.MODELS)), resources.as_uri()


def _fuzz(fuzzers, fmu, seed, sequences, timeout):
    """Run the driver; returns its counts. Any sanitizer report, abort or leak fails."""
    exes, resources = fuzzers
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:halt_on_error=1", UBSAN_OPTIONS="print_stacktrace=1")
    proc = subprocess.run([str(exes[fmu]), str(seed), str(sequences), resources], capture_output=True, text=True,
                          timeout=timeout, env=env)
    assert proc.returncode == 0 and "Sanitizer" not in proc.stderr and "runtime error" not in proc.stderr, \
        proc.stderr[-4000:]
    counts = dict(re.findall(r"(\w+) (\d+)", proc.stdout))
    return {k: int(v) for k, v in counts.items()}


# Sequences per FMU: the controller's designs cost the most under the sanitizers.
SHORT = {"plant": 300, "road": 300, "controller": 40}
STRESS = {"plant": 10_000, "road": 10_000, "controller": 1_000}


@pytest.mark.parametrize("fmu", list(native.MODELS))
def test_fuzz_sanitized_short(fuzzers, fmu):
    """640 seeded sequences over the three FMUs (seed 1): no sanitizer finding, no fmi2Fatal,
    a refused state never changes the instance; states are both restored and refused, steps are made."""
    counts = _fuzz(fuzzers, fmu, 1, SHORT[fmu], timeout=300)
    assert counts["sequences"] == SHORT[fmu]
    assert counts["steps"] > 100 and counts["restored"] > 20 and counts["refused"] > 20, counts


@pytest.mark.stress
@pytest.mark.parametrize("fmu", list(native.MODELS))
def test_fuzz_sanitized_stress(fuzzers, fmu):
    """21,000 sequences in all (seed 2), under the sanitizers, as the short run."""
    counts = _fuzz(fuzzers, fmu, 2, STRESS[fmu], timeout=3600)
    assert counts["sequences"] == STRESS[fmu] and counts["refused"] > 500 and counts["restored"] > 500, counts


# --- the blob's header -----------------------------------------------------------------------------------

def _instance(native_dir, fmu, params, name="n"):
    return initialized(native.native_paths(native_dir)[fmu], params, name)


def _blob(inst):
    state = inst.slave.getFMUstate()
    try:
        return bytearray(inst.slave.serializeFMUstate(state))
    finally:
        inst.slave.freeFMUstate(state)


def test_state_header_carries_version_length_checksum_and_guid(native_dir):
    """Magic "SPSTATE\\0", version 2, the blob's own length, the CRC-32 (as zlib's) of every byte after
    the checksum field, the GUID of the model description; the blob's length is a multiple of 8."""
    inst = _instance(native_dir, "plant", {})
    try:
        blob = _blob(inst)
        version, length, checksum, guid_length = np.frombuffer(bytes(blob[8:40]), dtype="<u8")
        guid = bytes(blob[40:40 + int(guid_length)]).decode()
        assert blob[:8] == MAGIC and version == 2 and length == len(blob) and len(blob) % 8 == 0
        assert checksum == zlib.crc32(bytes(blob[32:]))
        assert guid == inst.md.guid
    finally:
        inst.free()


# --- targeted: each restored field out of range is refused ------------------------------------------------

def _blobs_over_steps(inst, first, last):
    """The serialized state at each k in first..last (the instance stepped with seeded inputs)."""
    rng = np.random.default_rng(5)
    blobs = {}
    for k in range(last + 1):
        if k >= first:
            blobs[k] = _blob(inst)
        random_step(inst, k, rng)
    return blobs


def _offsets(blobs, value_of):
    """(offset, width) of every little-endian integer field that equals value_of(k) in each blob."""
    found = []
    size = len(next(iter(blobs.values())))
    assert all(len(b) == size for b in blobs.values()), "the blobs must have one layout"
    for width in (8, 4):
        for offset in range(0, size - width + 1):
            if all(int.from_bytes(b[offset:offset + width], "little", signed=True) == value_of(k)
                   for k, b in blobs.items()):
                found.append((offset, width))
        if found:
            return found
    return found


def _patched(blob, offset, width, value):
    out = bytearray(blob)
    out[offset:offset + width] = value.to_bytes(width, "little", signed=True)
    return _valid(out)


def _valid(blob):
    """The blob with its length and checksum fields made to fit its bytes (when it has them)."""
    blob = bytearray(blob)
    if blob[:8] == MAGIC and len(blob) >= 32:
        blob[16:24] = len(blob).to_bytes(8, "little")
        blob[24:32] = zlib.crc32(bytes(blob[32:])).to_bytes(8, "little")
    return blob


def _refused(inst, blob):
    """Deserialize and set blob: the status (fmi2Error expected) and what was logged meanwhile."""
    since = len(inst.messages)
    try:
        state = inst.slave.deSerializeFMUstate(bytes(blob))
    except FMICallException as exc:
        return exc.status, inst.log_text(since)
    try:
        inst.slave.setFMUstate(state)
        status = 0
    except FMICallException as exc:
        status = exc.status
    finally:
        inst.slave.freeFMUstate(state)
    return status, inst.log_text(since)


# fmu, parameters, the field's values over k (in the order the fields appear: index -1 is the last
# match, the model's own counter after the FMU's), which match, the value written, what the log names
CASES = [
    ("plant", {"plant.delay": 0.03}, lambda k: k % 3, 0, 10**8, "plant state: head must be within 0..2"),
    ("plant", {"plant.delay": 0.03}, lambda k: k % 3, 0, -1, "plant state: head must be within 0..2"),
    ("plant", {"plant.delay": 0.03}, lambda k: k, -1, INT64_MAX, "plant state: step_count must be within"),
    ("plant", {"plant.delay": 0.03}, lambda k: k, 0, INT64_MAX, "steps must be within 0..100000000"),
    ("road", {"controller.preview": 0.05}, lambda k: k % 6, 0, 10**8, "road state: head must be within 0..5"),
    ("road", {"controller.preview": 0.05}, lambda k: k, -1, INT64_MAX, "road state: step_count must be within"),
    ("road", {"controller.preview": 0.05}, lambda k: k, 0, 10**8, "road state: step_count must be within"),
    ("controller", {"controller.delay": 0.02, "controller.preview": 0.03}, lambda k: k, -1, INT64_MAX,
     "controller state: step_count must be within"),
    # the streams' next samples: 2 (k + 1) (sensors), k + 1 (look-ahead), k + Np + 1 (random road)
    ("plant", {"plant.delay": 0.03}, lambda k: 2 * (k + 1), 0, 17,
     "plant state: the sensor generator's index must be 18 (the sample after the saved step's), got 17"),
    ("road", {"controller.preview": 0.05}, lambda k: k + 1, 0, 10,
     "road state: the look-ahead generator's index must be 9 (the sample after the saved step's), got 10"),
    ("road", {"controller.preview": 0.05}, lambda k: k + 6, 0, 2**62,
     "road state: the road generator's index must be 14 (the sample after the saved step's), got 4611686018427387904"),
    ("controller", {"controller.delay": 0.02, "controller.preview": 0.03}, lambda k: k % 2, -1, 2,
     "controller state: command_head must be within 0..1"),
    ("controller", {"controller.delay": 0.02, "controller.preview": 0.03}, lambda k: k % 4, -1, -1,
     "controller state: road_head must be within 0..3"),
]


@pytest.mark.parametrize("fmu, params, value_of, which, value, message", CASES,
                         ids=[f"{c[0]}-{c[5].split(':')[-1].split()[0]}-{c[4]}" for c in CASES])
def test_out_of_range_field_is_refused_and_the_instance_unchanged(native_dir, fmu, params, value_of, which,
                                                                   value, message):
    """A state whose one field is out of range (the checksum valid) is refused with fmi2Error and a
    message naming the field; the instance then steps exactly as an untouched twin does."""
    source = _instance(native_dir, fmu, params, "source")
    try:
        blobs = _blobs_over_steps(source, 4, 12)
    finally:
        source.free()
    offsets = _offsets(blobs, value_of)
    assert offsets, "the field is not in the blob"
    offset, width = offsets[which]
    _refused_and_unchanged(native_dir, fmu, params, _patched(blobs[8], offset, width, value), message)


def _refused_and_unchanged(native_dir, fmu, params, blob, message):
    """Set ``blob`` on an instance 3 steps in: refused with fmi2Error and ``message`` logged; the instance
    then steps exactly as an untouched twin does."""
    victim = _instance(native_dir, fmu, params, "victim")
    twin = _instance(native_dir, fmu, params, "twin")
    try:
        rng_v, rng_t = np.random.default_rng(9), np.random.default_rng(9)
        for k in range(3):
            random_step(victim, k, rng_v)
            random_step(twin, k, rng_t)
        status, log = _refused(victim, blob)
        assert status == FMI2_ERROR and message in log, log
        assert "the instance is unchanged" in log
        for k in range(3, 10):
            random_step(victim, k, rng_v)
            random_step(twin, k, rng_t)
            assert outputs(victim) == outputs(twin)
    finally:
        victim.free()
        twin.free()


def test_non_finite_estimate_is_refused_and_the_instance_unchanged(native_dir):
    """A controller state whose last stored estimate element (the road ring's last slot) is NaN, the
    checksum valid: refused with fmi2Error naming the element; the instance then steps as its twin."""
    params = {"controller.delay": 0.02, "controller.preview": 0.03}  # n = 4 + 2 + 3 + 1 = 10
    source = _instance(native_dir, "controller", params, "source")
    try:
        blob = _blobs_over_steps(source, 6, 6)[6]
    finally:
        source.free()
    blob[-8:] = np.array([np.nan]).tobytes()
    _refused_and_unchanged(native_dir, "controller", params, _valid(blob),
                           "controller state: estimate element 9 (as stored) must be finite, got nan")


def _string_offset(blob, text):
    at = bytes(blob).find(text.encode())
    assert at > 0
    return at


@pytest.mark.parametrize("cut", ["64", "string"])
def test_truncated_blob_with_a_valid_header_is_refused(native_dir, cut):
    """A road state cut to 64 bytes, or inside the String road.profile, its length (and checksum) made
    to fit: refused with fmi2Error naming where the blob ends, the instance unchanged."""
    inst = _instance(native_dir, "road", {})
    twin = _instance(native_dir, "road", {}, "twin")
    try:
        blob = _blob(inst)
        size = 64 if cut == "64" else _string_offset(blob, "random") + 3
        short = bytearray(blob[:size])
        length_at = [o for o, _ in _offsets({0: blob}, lambda k: len(blob))]
        for offset in length_at:  # the blob's own length field, in any layout
            short[offset:offset + 8] = size.to_bytes(8, "little")
        status, log = _refused(inst, _valid(short))
        assert status == FMI2_ERROR and "the blob ends" in log, log
        rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
        for k in range(5):
            random_step(inst, k, rng_a)
            random_step(twin, k, rng_b)
            assert outputs(inst) == outputs(twin)
    finally:
        inst.free()
        twin.free()


@pytest.mark.parametrize("change, message", [
    ("flip", "the checksum does not match"),
    ("version", "state format version 3 is not this FMU's (2)"),
    ("extend", "the state says it has"),
    ("guid", "the state is of another FMU"),
])
def test_corrupted_or_foreign_blob_is_refused(native_dir, change, message):
    """A bit flipped in the body, another version, bytes appended, the GUID of another FMU: refused
    with fmi2Error and the reason."""
    inst = _instance(native_dir, "plant", {})
    try:
        blob = _blob(inst)
        if change == "flip":
            blob[len(blob) // 2] ^= 0x10
        elif change == "version":
            blob[8:16] = (3).to_bytes(8, "little")
        elif change == "extend":
            blob += bytes(8)
        else:
            at = _string_offset(blob, inst.md.guid) + 2
            blob[at] = ord("0") if blob[at] != ord("0") else ord("1")
            blob = _valid(blob)
        status, log = _refused(inst, blob)
        assert status == FMI2_ERROR and message in log, log
    finally:
        inst.free()


def test_step_past_the_run_limit_is_refused(native_dir):
    """A state at the last step the limit allows (scenario.MAX_STEPS, written into both counters and
    the sensor stream's position) is restored; the next doStep is fmi2Error naming the limit, and no
    counter overflows."""
    inst = _instance(native_dir, "plant", {"plant.delay": 0.0})
    try:
        blobs = _blobs_over_steps(inst, 4, 8)
        blob = blobs[6]
        for offset, width in _offsets(blobs, lambda k: k):
            blob = _patched(blob, offset, width, 10**8)
        for offset, width in _offsets(blobs, lambda k: 2 * (k + 1)):  # the sensor stream's next sample
            blob = _patched(blob, offset, width, 2 * (10**8 + 1))
        status, log = _refused(inst, blob)
        assert status == 0, log
        since = len(inst.messages)
        with pytest.raises(FMICallException) as exc:
            inst.slave.doStep(1e6, 0.01)
        assert exc.value.status == FMI2_ERROR
        assert "the run has reached the limit of 100000000 steps" in inst.log_text(since)
    finally:
        inst.free()
