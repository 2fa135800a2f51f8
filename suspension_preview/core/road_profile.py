"""A measured road profile file: read, its rows parsed and refused by one grammar, its limits.

A measured profile (``road.profile = "file"``, ``road.path``) is a CSV text file that both FMU
families read by the same rules, with the same messages (``native/fmi/model_road.c`` follows this
text):

* ``road.path`` names a regular file (not a FIFO, device, directory or socket) of at most
  :data:`MAX_PROFILE_BYTES` bytes (16 MiB) and :data:`MAX_PROFILE_ROWS` rows (500,000 lines,
  every kind counted). It is opened without blocking and read once, when the road is built.
* Rows end with LF or CR LF; a UTF-8 byte order mark at the start of the file is ignored. Row
  numbers count every line of the file from 1.
* A row that is empty, holds only blanks (spaces, tabs), or whose first non-blank character is
  ``#`` is skipped.
* A data row is two fields separated by one comma: distance (m), height (m). Each field is a
  decimal number with optional blanks around it,
  ``blanks? [+-]? (digits ("." digits?)? | "." digits) ([eE] [+-]? digits)? blanks?``,
  and nothing else: no hexadecimal, inf, nan, underscores, quotes or other white space. A number
  beyond the range of a double (``1e999``) is refused; one below it reads as 0 or a subnormal.
* The first row that is not skipped may be a header (anything that is not a data row); every
  later row that is not skipped must be a data row.
* The data: at least 2 rows, distance increasing strictly, ``|distance| <= 1e9`` m
  (:data:`~.road.MAX_ROAD_DISTANCE`), ``|height| <= 10`` m (:data:`~.road.MAX_ROAD_HEIGHT`): the checks of
  :class:`~.road.MeasuredRoad`.
* A refusal names the row and quotes at most the first :data:`PROFILE_FIELD_SHOWN` characters of
  the offending field (never a whole row), so a file that is not a profile is not copied into
  messages.
"""

import errno
import math
import os
import re
import stat

import numpy as np

from ..common.errors import ParameterError, shown

#: Largest profile file (bytes): 16 MiB, read and checked in well under a second.
MAX_PROFILE_BYTES = 16 * 1024 * 1024
#: The limit as the messages of both families show it: "16777216 bytes (16 MiB)".
MAX_PROFILE_BYTES_SHOWN = f"{MAX_PROFILE_BYTES} bytes ({MAX_PROFILE_BYTES / 2**20:g} MiB)"

#: Most rows (lines of the file: data, header, comments and empty ones) a profile file may have.
MAX_PROFILE_ROWS = 500_000

#: Characters of an offending field that a profile's message quotes.
PROFILE_FIELD_SHOWN = 20

#: One field of a data row (the module docstring's grammar).
_DECIMAL = re.compile(rb"[ \t]*[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t]*")

#: Bytes a data row may hold (its CR only at its end): a fast first test; float() then judges
#: each field, and over these characters it accepts exactly the grammar of _DECIMAL.
_DATA_BYTES = np.zeros(256, dtype=bool)
_DATA_BYTES[list(b"0123456789+-.eE \t,\n\r")] = True

_BOM = b"\xef\xbb\xbf"

_FILE_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
               (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _read_profile_file(name):
    """The bytes of the profile file ``name``: a regular file of at most MAX_PROFILE_BYTES.

    Opened without blocking (a FIFO with no writer does not hang), then judged by fstat of the
    opened descriptor, so that what is read is what was judged.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(name, flags)
    except OSError as exc:
        if exc.errno == errno.ENOENT:
            raise ParameterError(f"road.path must name an existing file, got {shown(name)}") from None
        raise ParameterError(f"road.path must name a readable file, got {shown(name)} ({exc.strerror})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = next((text for test, text in _FILE_KINDS if test(mode)), "not a regular file")
            raise ParameterError(f"road.path must name a regular file, got {shown(name)}, {kind}")
        chunks, size = [], 0
        while size <= MAX_PROFILE_BYTES:  # a file may be longer than fstat said (/proc)
            chunk = os.read(fd, MAX_PROFILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise ParameterError(f"road.path must name a readable file, got {shown(name)} ({exc.strerror})") from None
    finally:
        os.close(fd)
    if size > MAX_PROFILE_BYTES:
        raise ParameterError(f"road profile {name} is larger than {MAX_PROFILE_BYTES_SHOWN}, the limit")
    return b"".join(chunks)


def _field_text(field):
    """The first PROFILE_FIELD_SHOWN characters of a field (blanks around it removed), quoted, with
    every byte outside printable ASCII as ``\\xNN``; ``...`` follows a longer field."""
    field = field.strip(b" \t")
    text = "".join(chr(b) if 0x20 <= b < 0x7F and b not in b"'\\" else
                   (f"\\{chr(b)}" if b in b"'\\" else f"\\x{b:02x}") for b in field[:PROFILE_FIELD_SHOWN])
    return f"'{text}'" + ("..." if len(field) > PROFILE_FIELD_SHOWN else "")


def _row_refusal(name, number, row):
    """The message refusing row ``number`` (its bytes ``row``, the line end removed) as a data row."""
    fields = row.split(b",")
    start = f"road profile {name}: row {number} must be two numbers (distance, height)"
    if len(fields) != 2:
        return f"{start}, got {len(fields)} field{'s' if len(fields) != 1 else ''}"
    for i, field in enumerate(fields, start=1):
        if not _DECIMAL.fullmatch(field):
            return f"{start}, field {i} is not a decimal number: {_field_text(field)}"
        if math.isinf(float(field)):
            return f"{start}, field {i} is beyond the range of a double: {_field_text(field)}"
    return None


def _number_or_nan(field):
    try:
        return float(field)
    except ValueError:
        return math.nan


def _first_non_blank(buf, starts, stops):
    """Index of the first byte of each row ``buf[starts:stops]`` that is not a blank (``stops`` if none)."""
    first = starts.copy()
    rows = np.flatnonzero(starts < stops)
    for _ in range(4):  # rows rarely start with more blanks: for the rest, every non-blank byte's index
        at = buf[first[rows]]
        rows = rows[(at == ord(" ")) | (at == ord("\t"))]
        first[rows] += 1
        rows = rows[first[rows] < stops[rows]]
        if not rows.size:
            return first
    non_blank = np.append(np.flatnonzero((buf != ord(" ")) & (buf != ord("\t"))), buf.size)
    first[rows] = np.minimum(non_blank[np.searchsorted(non_blank, first[rows])], stops[rows])
    return first


def _parse_profile(data, name):
    """Distance and height (m) of the data rows of a profile file's bytes (rules: module docstring).

    Vectorized over the whole file (a loop over rows would take seconds on the largest one); the
    first refused row in file order is described by :func:`_row_refusal`.
    """
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    buf = np.frombuffer(data, dtype=np.uint8)
    size = buf.size
    ends = np.flatnonzero(buf == ord("\n"))
    count = ends.size + (1 if size and buf[-1] != ord("\n") else 0)
    if count > MAX_PROFILE_ROWS:
        raise ParameterError(f"road profile {name} has more than {MAX_PROFILE_ROWS} rows, the limit")
    if count == 0:
        return np.zeros(0), np.zeros(0)
    starts = np.concatenate(([0], ends + 1))[:count]
    stops = np.append(ends, size)[:count]  # each row without its LF
    returns = np.flatnonzero(buf == ord("\r"))
    inner = returns[(returns + 1 < size) & (buf[np.minimum(returns + 1, size - 1)] != ord("\n"))]
    cr = (stops > starts) & (buf[np.maximum(stops - 1, 0)] == ord("\r"))
    stops = stops - cr  # ... and without its CR
    first = _first_non_blank(buf, starts, stops)
    content = (first < stops) & (buf[np.minimum(first, size - 1)] != ord("#"))
    commas = np.flatnonzero(buf == ord(","))
    one_comma = np.diff(np.searchsorted(commas, np.append(starts, size))) == 1
    others = np.logical_or.reduceat(~_DATA_BYTES[buf], starts)  # a byte no data row holds (CR aside)
    candidate = content & one_comma & ~others
    candidate[np.searchsorted(starts, inner, side="right") - 1] = False  # a CR inside the row
    candidate = np.flatnonzero(candidate)
    decimal = np.zeros(count, dtype=bool)  # two decimal numbers
    finite = np.zeros(count, dtype=bool)   # ... within the range of a double: a data row
    values = np.zeros((0, 2))
    if candidate.size:
        keep = np.zeros(count, dtype=bool)
        keep[candidate] = True
        text = buf[np.repeat(keep, np.diff(np.append(starts, size)))].tobytes()
        fields = text.replace(b"\r", b"").replace(b",", b"\n").split(b"\n")[:2 * candidate.size]
        try:
            values = np.fromiter(map(float, fields), dtype=float, count=len(fields)).reshape(-1, 2)
        except ValueError:  # some field is not a number (nan marks it: float() never gives nan here)
            values = np.fromiter(map(_number_or_nan, fields), dtype=float, count=len(fields)).reshape(-1, 2)
        decimal[candidate] = ~np.isnan(values).any(axis=1)
        finite[candidate] = np.isfinite(values).all(axis=1)
    listed = np.flatnonzero(content)
    refused = listed[~finite[listed]]
    if listed.size and not decimal[listed[0]]:  # one header row is allowed, before the data
        refused = refused[1:]
    if refused.size:
        i = refused[0]
        raise ParameterError(_row_refusal(name, i + 1, data[starts[i]:stops[i]]))
    rows = values[finite[candidate]]
    return rows[:, 0], rows[:, 1]


def read_profile(name):
    """Distance and height (m), two arrays, of the data rows of the profile file ``name`` (rules: module
    docstring); raises :class:`ParameterError` naming the path, the row and the rule."""
    return _parse_profile(_read_profile_file(name), name)
