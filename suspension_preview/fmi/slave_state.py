"""The FMU state of the project's pythonfmu FMUs as one blob: written, read, and its body checked field by field.

The blob (format 2): a header of magic, version, the blob's length, its CRC-32 (zlib's) over every byte
after the checksum field, the GUID's length (all little-endian 64-bit), the GUID in UTF-8 padded with
zero bytes to a multiple of 8, then the body as UTF-8 JSON of plain data: the FMU's variables'
values, its error, whether its model is built, its mode, its clock ``[startTime (s), samples]`` and
the model's own state (:meth:`~.slave.ProjectSlave.capture`). A blob is refused with a
:class:`~suspension_preview.common.errors.FmuError` that names what is wrong before anything of it is used.
"""

import json
import math
import struct
import zlib

from ..common.errors import FmuError
from ..core.scenario import MAX_STEPS

#: The blob's first 8 bytes, and the version of its format (the module's docstring).
STATE_MAGIC = b"SPSTATE\0"
STATE_VERSION = 2
_STATE_HEADER = struct.Struct("<8sQQQQ")
_CHECKED_FROM = 32  # the checksum covers the bytes from here to the end
_MAX_GUID = 256
#: The modes of an instance a state may hold.
MODES = ("instantiated", "initialization", "stepping")


def encode_state(guid, body):
    """The state blob of ``body`` (JSON-able plain data) for the FMU of ``guid``."""
    name = guid.encode()
    text = json.dumps(body, separators=(",", ":")).encode()
    padding = b"\0" * (-len(name) % 8)
    length = _STATE_HEADER.size + len(name) + len(padding) + len(text)
    checked = struct.pack("<Q", len(name)) + name + padding + text
    return struct.pack("<8sQQQ", STATE_MAGIC, STATE_VERSION, length, zlib.crc32(checked)) + checked


def decode_state(blob, guid):
    """The body of a state blob for the FMU of ``guid``; raises FmuError naming what is wrong."""
    if not isinstance(blob, bytes) or len(blob) < _STATE_HEADER.size:
        raise FmuError(f"the state has {len(blob) if isinstance(blob, bytes) else 0} bytes, fewer than its header")
    magic, version, length, checksum, guid_length = _STATE_HEADER.unpack_from(blob)
    if magic != STATE_MAGIC:
        raise FmuError("not a state of a suspension-preview FMU (no \"SPSTATE\" magic)")
    if version != STATE_VERSION:
        raise FmuError(f"state format version {version} is not this FMU's ({STATE_VERSION})")
    if length != len(blob):
        raise FmuError(f"the state says it has {length} bytes, got {len(blob)}")
    if checksum != zlib.crc32(blob[_CHECKED_FROM:]):
        raise FmuError("the checksum does not match the bytes: the state is corrupted")
    end = _STATE_HEADER.size + guid_length
    if guid_length > _MAX_GUID or end + (-guid_length % 8) > len(blob):
        raise FmuError(f"the GUID's length must be within 0..{_MAX_GUID} and inside the blob, got {guid_length}")
    if blob[_STATE_HEADER.size:end].decode(errors="replace") != guid:
        raise FmuError(f"the state is of another FMU: GUID {blob[_STATE_HEADER.size:end].decode(errors='replace')!r}, "
                       f"this FMU's is {guid}")
    try:
        return json.loads(blob[end + (-guid_length % 8):].decode())
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise FmuError(f"the state's body is not JSON: {exc}") from None


def checked_values(values, current):
    """The variables' values of a state body: exactly the names of ``current`` (this FMU's values), each of
    its type."""
    if not isinstance(values, dict) or set(values) != set(current):
        given = set(values) if isinstance(values, dict) else set()
        raise FmuError(f"the state's values must name exactly this FMU's parameters and inputs; missing "
                       f"{sorted(set(current) - given)[:5]!r}, extra {sorted(given - set(current))[:5]!r}")
    out = {}
    for name, value in values.items():
        start = current[name]
        if isinstance(start, bool):
            ok = isinstance(value, bool)
        elif isinstance(start, int):
            ok = isinstance(value, int) and not isinstance(value, bool) and -2**31 <= value < 2**31
        elif isinstance(start, float):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            value = float(value) if ok else value
        else:
            ok = isinstance(value, str)
        if not ok:
            raise FmuError(f"the state's {name} must be a {type(start).__name__}, got {value!r:.60}")
        out[name] = value
    return out


def checked_body(body, current):
    """A decoded state body, every field checked for the FMU whose variables' values are ``current``: the
    body with its values as :func:`checked_values` gives them. Raises FmuError naming the field."""
    if not isinstance(body, dict) or set(body) != {"values", "error", "started", "mode", "clock", "model"}:
        raise FmuError("the state's body must hold exactly values, error, started, mode, clock and model")
    values = checked_values(body["values"], current)
    error, started, mode = body["error"], body["started"], body["mode"]
    if not (error is None or isinstance(error, str)) or not isinstance(started, bool) or mode not in MODES:
        raise FmuError(f"the state's error (text or null), started (a flag) or mode (one of "
                       f"{', '.join(MODES)}) is not valid: {error!r:.60}, {started!r}, {mode!r:.20}")
    if (mode == "instantiated" and started) or (mode == "stepping" and not started):
        raise FmuError(f"the state's model is {'built' if started else 'missing'} in mode {mode}")
    clock = body["clock"]
    if not (isinstance(clock, list) and len(clock) == 2 and isinstance(clock[0], (int, float))
            and not isinstance(clock[0], bool) and math.isfinite(clock[0]) and type(clock[1]) is int
            and 0 <= clock[1] <= MAX_STEPS and (mode == "stepping" or clock[1] == 0)):
        raise FmuError(f"the state's clock must be [a finite startTime in s, a count of samples within "
                       f"0..{MAX_STEPS}, 0 before stepping], got {clock!r:.60}")
    return {**body, "values": values}
