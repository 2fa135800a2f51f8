"""The pythonfmu FMUs' state blobs: format 2 (magic, version, length, CRC-32, GUID, then a JSON body
of plain data; nothing is unpickled or evaluated), every restored field checked before anything
changes. pythonfmu 0.7 can only refuse with fmi2Fatal (its wrapper turns any exception into it);
the reason is logged, the instance is left as it was and steps on as an untouched twin does.

The crafted blobs are made from the FMU's own state by editing its JSON body, in either layout
(the format-2 blob, or pythonfmu's plain JSON), with the checksum made valid again; the child
process that hosts the FMUs takes CASES and edited from here.
"""

import json
import struct
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import pytest

from suspension_preview.common.errors import ParameterError
from suspension_preview.core.noise import Stream, check_generator_state
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.slave_state import STATE_MAGIC, decode_state, encode_state

from helpers import start


def edited(blob, edit):
    """``blob`` with its JSON body passed through ``edit`` (a function changing the dict in place)."""
    if blob[:8] == STATE_MAGIC:
        guid_length = struct.unpack_from("<Q", blob, 32)[0]
        start_of_body = 40 + guid_length + (-guid_length % 8)
        body = json.loads(blob[start_of_body:])
        edit(body)
        checked = blob[32:start_of_body] + json.dumps(body).encode()
        return STATE_MAGIC + struct.pack("<QQQ", 2, 32 + len(checked), zlib.crc32(checked)) + checked
    body = json.loads(blob)
    edit(body)
    return json.dumps(body).encode()


def test_blob_layout_and_round_trip():
    """Header fields as documented, the CRC-32 over the bytes after it, the GUID padded to 8 bytes;
    decode_state gives the body back; every corruption is refused with its reason."""
    body = {"values": {"a": 1.5}, "model": None}
    blob = encode_state("{guid-1}", body)
    magic, version, length, checksum, guid_length = struct.unpack_from("<8sQQQQ", blob)
    assert (magic, version, length, guid_length) == (STATE_MAGIC, 2, len(blob), 8)
    assert checksum == zlib.crc32(blob[32:]) and blob[40:48] == b"{guid-1}"
    assert decode_state(blob, "{guid-1}") == body
    flipped = bytearray(blob)
    flipped[-3] ^= 1
    for bad, message in [(blob[:20], "fewer than its header"), (b"X" + blob[1:], "no \"SPSTATE\" magic"),
                         (blob + b" ", "the state says it has"), (bytes(flipped), "checksum does not match")]:
        with pytest.raises(Exception, match=message):
            decode_state(bad, "{guid-1}")
    with pytest.raises(Exception, match="the state is of another FMU"):
        decode_state(blob, "{guid-2}")


@pytest.mark.parametrize("state, message", [
    ({"stream": 1, "index": 8, "extra": 0}, "extra"),
    ({"stream": 1}, "missing"),
    ({"stream": 2, "index": 8}, r"rng.stream must be 1, got 2"),
    ({"stream": 1, "index": 7}, r"rng.index must be 8 \(the sample after the saved step's\), got 7"),
    ({"stream": 1, "index": -1}, "rng.index"),
    ({"stream": 1, "index": 8.5}, "rng.index"),
])
def test_generator_state_is_checked(state, message):
    with pytest.raises(ParameterError, match=message):
        check_generator_state("rng", state, 1, 8)
    g = Stream(1, 1)
    g.normals(8)
    assert check_generator_state("rng", g.get_state(), 1, 8) == {"stream": 1, "index": 8}


# (FMU, parameters, edit of the JSON body, what the log names)
def _model(key, value, inner=None):
    def edit(body):
        target = body["model"] if inner is None else body["model"][inner]
        target[key] = value
    return edit


def _extra_value(body):
    body["values"]["__class__"] = 1.0


CASES = [
    ("road", {}, _model("step_count", -5), "road state step_count must be an integer within 0..100000000"),
    ("road", {}, _model("step_count", 10**12), "road state step_count must be an integer within 0..100000000"),
    ("plant", {"plant.delay": 0.03}, _model("commands", [0.0] * 1000, "plant"),
     "plant state commands must be a list of 3 numbers"),
    ("plant", {}, _model("step_count", 2**63, "plant"), "plant state step_count must be an integer"),
    ("controller", {"controller.delay": 0.02, "controller.preview": 0.03}, _model("dropouts", [-1, 0, 0], "controller"),
     "controller state dropouts of measured_suspension_travel must be an integer within 0..4, got -1"),
    ("controller", {"controller.delay": 0.02, "controller.preview": 0.03}, _model("head", 14, "controller"),
     "controller state head must be an integer within 0..13, got 14"),
    ("controller", {"controller.delay": 0.02, "controller.preview": 0.03}, _model("warned", ["__import__"]),
     "controller FMU state warned must list channels"),
    ("plant", {}, _extra_value, "the state's values must name exactly this FMU's parameters and inputs"),
    ("road", {}, _model("rng", {"stream": 2, "index": 4}), "road state rng.index must be 5"),
    ("plant", {}, _model("rng", {"stream": 1, "index": 2**62}, "plant"), "plant state rng.index must be 10"),
    ("plant", {}, _model("rng", {"stream": 2, "index": 10}, "plant"), "plant state rng.stream must be 1, got 2"),
    ("road", {}, lambda body: body.update(clock=[0.0, -1]), "the state's clock must be [a finite startTime in s"),
    ("road", {}, lambda body: body.update(clock=[float("nan"), 4]), "the state's clock must be [a finite startTime"),
]

_HOST = textwrap.dedent("""
    import json, sys
    import numpy as np
    from fmpy.fmi1 import FMICallException
    sys.path.insert(0, sys.argv[2])
    from test_fmu_state import CASES, edited
    from helpers import initialized as up, random_step as step

    paths = json.loads(sys.argv[1])
    out = []
    for fmu, params, edit, message in CASES:
        victim, twin = up(paths[fmu], params, "victim"), up(paths[fmu], params, "twin")
        rng_v, rng_t = np.random.default_rng(4), np.random.default_rng(4)
        for k in range(4):
            step(victim, k, rng_v), step(twin, k, rng_t)
        state = victim.slave.getFMUstate()
        blob = edited(victim.slave.serializeFMUstate(state), edit)
        victim.slave.freeFMUstate(state)
        since = len(victim.messages)
        try:
            victim.slave.setFMUstate(victim.slave.deSerializeFMUstate(blob))
            status = 0
        except FMICallException as exc:
            status = exc.status
        log = victim.log_text(since)
        same = all(step(victim, k, rng_v) == step(twin, k, rng_t) for k in range(4, 10))
        out.append([status, log, same])
        victim.free()
        twin.free()
    print(json.dumps(out))
""")


def test_crafted_states_are_refused_and_the_instance_unchanged(fmu_dir):
    """Each crafted state (a counter out of range, a ring of the wrong size, a window's head beyond its
    buffer, a negative dropout count, an unknown channel, a variable that is not the FMU's) is refused
    (fmi2Fatal, the only refusal pythonfmu 0.7 has) with the field named in the log; the instance then
    steps exactly as its untouched twin. Run in a child process, as a host would."""
    paths = {name: str(path) for name, path in fmu_paths(fmu_dir).items()}
    proc = subprocess.run([sys.executable, "-c", _HOST, json.dumps(paths), str(Path(__file__).parent)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    for (fmu, _, _, message), (status, log, same) in zip(CASES, results):
        assert status == 4 and message in log and "the instance is unchanged" in log, (fmu, message, status, log)
        assert same, (fmu, message)


def test_direct_class_refuses_and_keeps_its_state():
    """The class itself: a blob of another FMU and a corrupted one raise FmuError (logged), and the
    state saved before is what the instance still holds."""
    road, _ = start("road", {})
    plant, _ = start("plant", {})
    for k in range(3):
        road.do_step(k * 0.01, 0.01)
    before = road._get_fmu_state()
    corrupted = bytearray(before)
    corrupted[len(before) // 2] ^= 1
    for bad in (plant._get_fmu_state(), bytes(corrupted), edited(before, _model("step_count", -1))):
        with pytest.raises(Exception, match="state refused, the instance is unchanged"):
            road._set_fmu_state(bad)
    assert road._get_fmu_state() == before
    assert road._error is None
