"""Archives and paths from outside: crafted SSP files and FMUs are refused before anything is written.

Each crafted file goes through :func:`read_system` and ``run --system FILE.ssp --out DIR``: exit 2,
one line on stderr naming the file and the member, no traceback, no file written anywhere but
where the test expects (the whole test folder, a fake HOME and TMPDIR included, is compared
before and after), temporaries removed and the output folder not created. The master is fed
crafted FMUs directly too.
"""

import _ctypes
import io
import os
import re
import stat
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import pytest

from suspension_preview.commands.cli import main
from suspension_preview.common.errors import SuspensionPreviewError
from suspension_preview.fmi.ssp import LOOP_NAME, read_system

PLANT_FMU = "resources/SuspensionPreviewPlant.fmu"
PLANT_SO = "binaries/linux64/SuspensionPreviewPlant.so"
SECRET = "SECRET-CONTENT-OF-A-LOCAL-FILE"


@pytest.fixture(scope="module")
def loop_ssp(fmu_dir, tmp_path_factory):
    """The paper's bump test as an SSP file (``export``)."""
    path = tmp_path_factory.mktemp("ssp") / f"{LOOP_NAME}.ssp"
    assert main(["export", "--ssp", str(path), "--fmu-dir", str(fmu_dir)]) == 0
    return path


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """A fake HOME and TMPDIR under ``tmp_path``; the current folder is ``tmp_path/work``."""
    import tempfile

    for name in ("home", "tmp", "work"):
        (tmp_path / name).mkdir()
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    monkeypatch.chdir(tmp_path / "work")
    return tmp_path


def tree(root):
    """Every path under ``root`` (links not followed) -> its size and mode, a snapshot to compare."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder) / name
            st = path.lstat()
            out[str(path.relative_to(root))] = (st.st_size if not stat.S_ISDIR(st.st_mode) else 0, st.st_mode)
    return out


# --- building crafted archives -------------------------------------------------------------------

def zip_bytes(members, compression=None):
    """A zip archive of ``members``: a list of (name or ZipInfo, bytes); a name is deflated, a ZipInfo keeps
    its compression unless ``compression`` is given."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as z, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a duplicate name is what some cases are made of
        for name, data in members:
            if compression is not None and isinstance(name, zipfile.ZipInfo):
                name.compress_type = compression
            z.writestr(name, data)
    return buffer.getvalue()


def members_of(data):
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        return [(i, z.read(i)) for i in z.infolist()]


def changed(data, replace=None, add=(), compression=None):
    """The zip ``data`` with members' bytes replaced (name -> bytes, or a function of the old bytes) and
    members added (a list of (name or ZipInfo, bytes))."""
    replace = replace or {}
    out = []
    for info, content in members_of(data):
        new = replace.get(info.filename, content)
        out.append((info, new(content) if callable(new) else new))
    return zip_bytes(out + list(add), compression)


def link(name, target):
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target.encode()


def crafted_ssp(loop_ssp, out, ssd=None, ssv=None, plant=None, add=(), fmus=None):
    """A copy of the loop's SSP: its SSD and plant .ssv edited (functions of the text), its plant FMU changed
    by ``plant(fmu bytes)`` (every FMU by ``fmus``), members ``add`` added."""
    replace = {}
    if fmus:
        with zipfile.ZipFile(loop_ssp) as z:
            replace.update({n: fmus for n in z.namelist() if n.endswith(".fmu")})
    if ssd:
        replace["SystemStructure.ssd"] = lambda b: ssd(b.decode()).encode()
    if ssv:
        replace["resources/plant_model.ssv"] = lambda b: ssv(b.decode()).encode()
    if plant:
        replace[PLANT_FMU] = plant
    out.write_bytes(changed(loop_ssp.read_bytes(), replace, add))
    return out


def in_fmu(**changes):
    return lambda fmu: changed(fmu, **changes)


def sub(old, new):
    def apply(text):
        assert old in text, old
        return text.replace(old, new)
    return apply


def doctype(declarations, reference, root_tag):
    """Put a DOCTYPE with ``declarations`` before the root element ``root_tag`` and ``reference`` as the
    first text in it."""
    def apply(text):
        start = text.index(root_tag)
        end = text.index(">", start) + 1
        return f"{text[:start]}<!DOCTYPE {root_tag[1:]} [{declarations}]>\n{text[start:end]}{reference}{text[end:]}"
    return apply


XXE = f'<!ENTITY secret SYSTEM "file://{{secret}}">'
LAUGHS = '<!ENTITY l0 "lol">' + "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10))


def elf_for_another_machine(so):
    """The shared object ``so`` with its ELF machine set to AArch64 (183)."""
    return so[:18] + (183).to_bytes(2, "little") + so[20:]


# --- the cases ------------------------------------------------------------------------------------
# (id, how to craft it from the loop's SSP: keyword arguments of crafted_ssp, the message's pattern)

def cases(secret):
    big_zeros = b"\0" * (20 * 2 ** 20)
    return [
        ("member traversal in the FMU", dict(plant=in_fmu(add=[("../../escaped.txt", b"x")])),
         r"bad\.ssp: component plant_model: resources/SuspensionPreviewPlant\.fmu: member '\.\./\.\./escaped\.txt' "
         r"has a "
         r"'\.' or '\.\.' part"),
        ("member traversal in the SSP", dict(add=[("resources/../../escaped.txt", b"x")]),
         r"bad\.ssp: member 'resources/\.\./\.\./escaped\.txt' has a '\.' or '\.\.' part"),
        ("absolute member", dict(plant=in_fmu(add=[("/tmp/escaped.txt", b"x")])),
         r"resources/SuspensionPreviewPlant\.fmu: member '/tmp/escaped\.txt' is absolute"),
        ("symlink member", dict(plant=in_fmu(add=[link("resources/passwd", "/etc/passwd")])),
         r"resources/SuspensionPreviewPlant\.fmu: member 'resources/passwd' is a symbolic link"),
        ("zip bomb by ratio", dict(plant=in_fmu(add=[("resources/zeros.bin", big_zeros)])),
         r"resources/SuspensionPreviewPlant\.fmu: member 'resources/zeros\.bin' declares more than 100 times its "
         r"compressed size"),
        ("too many members", dict(plant=in_fmu(add=[(f"resources/many/{i}", b"") for i in range(10_001)])),
         r"resources/SuspensionPreviewPlant\.fmu: 10[0-9]{3} members, more than 10000 \(MAX_MEMBERS\)"),
        ("backslash member", dict(plant=in_fmu(add=[("resources\\odd.txt", b"x")])),
         r"member 'resources\\\\odd\.txt' has a backslash"),
        ("drive-letter member", dict(plant=in_fmu(add=[("C:odd.txt", b"x")])),
         r"member 'C:odd\.txt' has a colon"),
        ("control character in a member", dict(plant=in_fmu(add=[("resources/odd\x01.txt", b"x")])),
         r"member 'resources/odd\\x01\.txt' has a control character"),
        ("duplicate member", dict(plant=in_fmu(add=[("modelDescription.xml", b"<x/>")])),
         r"member 'modelDescription\.xml' is in the archive twice"),
        ("a binary that is not a shared object", dict(plant=in_fmu(replace={PLANT_SO: b"#!/bin/sh\necho hi\n"})),
         rf"resources/SuspensionPreviewPlant\.fmu: {PLANT_SO} is not a shared library \(not an ELF file\)"),
        ("a binary for another machine", dict(plant=in_fmu(replace={PLANT_SO: elf_for_another_machine})),
         rf"resources/SuspensionPreviewPlant\.fmu: {PLANT_SO} is built for another machine \(its ELF machine is "
         rf"183, this machine's 62\)"),
        ("a shared object without the FMI functions", dict(plant=in_fmu(replace={
            PLANT_SO: Path(_ctypes.__file__).read_bytes()})),
         rf"resources/SuspensionPreviewPlant\.fmu: its binary cannot be loaded: {PLANT_SO}: undefined symbol: fmi2"),
        ("XXE in the SSD", dict(ssd=doctype(XXE.format(secret=secret), "&secret;", "<ssd:SystemStructureDescription")),
         r"bad\.ssp: SystemStructure\.ssd: has a document type declaration"),
        ("XXE in modelDescription.xml", dict(plant=in_fmu(replace={"modelDescription.xml": lambda b: doctype(
            XXE.format(secret=secret), "&secret;", "<fmiModelDescription")(b.decode()).encode()})),
         r"resources/SuspensionPreviewPlant\.fmu: modelDescription\.xml: has a document type declaration"),
        ("billion laughs in an SSV", dict(ssv=doctype(LAUGHS, "&l9;", "<ssv:ParameterSet")),
         r"bad\.ssp: resources/plant_model\.ssv: has a document type declaration"),
        ("parameter binding source out of the archive", dict(ssd=sub(
            'source="resources/plant_model.ssv"', f'source="../../{Path(secret).name}"')),
         rf"bad\.ssp: the ParameterBinding source \.\./\.\./{Path(secret).name} is not a member of the archive: it "
         r"has a '\.' or '\.\.' part"),
    ]


CASE_IDS = [c[0] for c in cases("x")]


@pytest.fixture
def secret(sandbox):
    path = sandbox / "home" / "secret.txt"
    path.write_text(SECRET)
    return path


@pytest.mark.parametrize("case", CASE_IDS)
def test_a_crafted_ssp_is_refused_before_anything_is_written(loop_ssp, sandbox, secret, capsys, case):
    _, changes, message = next(c for c in cases(str(secret)) if c[0] == case)
    path = crafted_ssp(loop_ssp, sandbox / "bad.ssp", **changes)
    before = tree(sandbox)
    with pytest.raises(SuspensionPreviewError, match=message) as raised:
        read_system(path)
    assert SECRET not in str(raised.value)
    assert tree(sandbox) == before
    out = sandbox / "out"
    assert main(["run", "--system", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("suspension-preview run: error: bad.ssp: ") and re.search(message, lines[0]), lines[0]
    assert "Traceback" not in captured.err and SECRET not in captured.err + captured.out
    assert not out.exists()
    assert tree(sandbox) == before  # nothing written anywhere, no temporary left in TMPDIR
    assert not os.listdir(sandbox / "tmp")


@pytest.mark.parametrize("name", ["../../escaped", "ABSOLUTE"])
def test_a_component_name_is_never_a_path(loop_ssp, sandbox, capsys, name):
    """A component named ``../../escaped`` or with an absolute path is a name only: the system runs, and the
    only files written are the results in the output folder."""
    if name == "ABSOLUTE":
        name = str(sandbox / "home" / "escaped")
    path = crafted_ssp(loop_ssp, sandbox / "named.ssp", ssd=lambda text: text.replace(
        'name="plant_model"', f'name="{name}"').replace('Element="plant_model"', f'Element="{name}"'))
    before = tree(sandbox)
    with read_system(path) as system:
        assert name in system.components
        assert all(name not in str(fmu) for fmu in system.fmus.values())
    out = sandbox / "out"
    assert main(["run", "--system", str(path), "--out", str(out)]) == 0
    capsys.readouterr()
    after = tree(sandbox)
    new = {p for p in set(after) - set(before)
           if not p.startswith(("out", "home/.cache/matplotlib", "home/.config/matplotlib"))}
    new -= {"home/.cache", "home/.config"}  # matplotlib's font cache, made on its first use
    assert new in (set(), {"out.lock"}), new
    assert {p: after[p] for p in before} == before
    assert not os.listdir(sandbox / "tmp")


def test_the_cli_refuses_a_crafted_ssp_in_a_process_of_its_own(loop_ssp, sandbox):
    """The real command: exit 2, one line, no traceback, TMPDIR left empty."""
    path = crafted_ssp(loop_ssp, sandbox / "bad.ssp", plant=in_fmu(add=[("resources\\odd.txt", b"x")]))
    before = tree(sandbox)
    done = subprocess.run([sys.executable, "-m", "suspension_preview.commands.cli", "run", "--system", str(path), "--out",
                           str(sandbox / "out")], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "TMPDIR": str(sandbox / "tmp"), "HOME": str(sandbox / "home")})
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "bad.ssp: component plant_model: resources/SuspensionPreviewPlant.fmu: member 'resources\\\\odd.txt' " \
           "has a " \
           "backslash" in done.stderr
    assert tree(sandbox) == before


def test_the_fmus_of_a_system_are_held_to_the_total_size_together(loop_ssp, sandbox, monkeypatch, capsys):
    """``MAX_TOTAL_BYTES`` (here lowered to 1.5 MiB) holds for the SSP, for each FMU, and for the FMUs of
    a system together: three FMUs of about 1.1 MB each pass one by one, not together."""
    monkeypatch.setattr("suspension_preview.fmi.archive.MAX_TOTAL_BYTES", int(1.5 * 2 ** 20))
    path = crafted_ssp(loop_ssp, sandbox / "bad.ssp")
    before = tree(sandbox)
    with pytest.raises(SuspensionPreviewError, match=r"bad\.ssp: member '[^']+': the archive declares more than "
                                                      r"1\.5 MiB uncompressed \(MAX_TOTAL_BYTES\)"):
        read_system(path)
    assert tree(sandbox) == before
    monkeypatch.setattr("suspension_preview.fmi.archive.MAX_TOTAL_BYTES", int(2.5 * 2 ** 20))
    small = crafted_ssp(loop_ssp, sandbox / "small.ssp",
                        fmus=lambda fmu: changed(fmu, compression=zipfile.ZIP_DEFLATED))
    with zipfile.ZipFile(small) as z:  # the FMUs deflated: the SSP and each FMU fit, the three together do not
        fmus = [zipfile.ZipFile(z.open(n)) for n in z.namelist() if n.endswith(".fmu")]
        assert sum(i.file_size for i in z.infolist()) < 2.5 * 2 ** 20
        assert all(sum(i.file_size for i in f.infolist()) < 2.5 * 2 ** 20 for f in fmus)
        assert sum(i.file_size for f in fmus for i in f.infolist()) > 2.5 * 2 ** 20
    before = tree(sandbox)
    assert main(["run", "--system", str(small), "--out", str(sandbox / "out")]) == 2
    err = capsys.readouterr().err
    assert re.search(r"small\.ssp: component \w+: resources/\w+\.fmu: the system's FMUs unpack to more than "
                     r"2\.5 MiB together", err), err
    assert tree(sandbox) == before


# --- the master's FMU unpacking -------------------------------------------------------------------

def crafted_fmu(fmu_dir, out, **changes):
    out.write_bytes(changed((fmu_dir / "SuspensionPreviewPlant.fmu").read_bytes(), **changes))
    return out


def test_the_master_refuses_an_fmu_with_a_traversal_member_before_unpacking(fmu_dir, sandbox):
    from suspension_preview.fmi.master import Master

    fmu = crafted_fmu(fmu_dir, sandbox / "bad.fmu", add=[("resources/../../../escaped.txt", b"x")])
    before = tree(sandbox)
    with pytest.raises(SuspensionPreviewError, match=r"bad\.fmu: member 'resources/\.\./\.\./\.\./escaped\.txt' "
                                                      r"has a '\.' or '\.\.' part"):
        Master({"plant": fmu}, 0.01)
    assert tree(sandbox) == before


@pytest.mark.parametrize("changes, message", [
    (dict(add=[("resources\\odd.txt", b"x")]), r"bad\.fmu: member 'resources\\\\odd\.txt' has a backslash"),
    (dict(replace={PLANT_SO: b"\0" * 64}), rf"bad\.fmu: {PLANT_SO} is not a shared library"),
], ids=["odd member name", "not a shared object"])
def test_the_master_refuses_a_bad_fmu_in_one_line(fmu_dir, sandbox, changes, message):
    from suspension_preview.fmi.master import Master

    fmu = crafted_fmu(fmu_dir, sandbox / "bad.fmu", **changes)
    before = tree(sandbox)
    with pytest.raises(SuspensionPreviewError, match=message) as raised:
        Master({"plant": fmu}, 0.01)
    assert len(str(raised.value).splitlines()) == 1
    assert tree(sandbox) == before


def test_a_member_whose_header_lies_about_its_size_is_refused_and_nothing_is_left(fmu_dir, sandbox):
    """A member that declares 10 bytes but holds 20 MB of zeros: zipfile stops at the declared size and the
    checksum fails; the folder unpacked so far is removed."""
    from suspension_preview.fmi.master import Master

    fmu = crafted_fmu(fmu_dir, sandbox / "bad.fmu", add=[("resources/zeros.bin", b"\0" * (20 * 2 ** 20))])
    data = bytearray(fmu.read_bytes())
    with zipfile.ZipFile(fmu) as z:
        info = z.getinfo("resources/zeros.bin")
    central = next(m.start() for m in re.finditer(re.escape(b"PK\x01\x02"), data)
                   if data[m.start() + 46:m.start() + 46 + len(info.filename)] == info.filename.encode())
    data[central + 24:central + 28] = (10).to_bytes(4, "little")  # uncompressed size in the central directory
    fmu.write_bytes(bytes(data))
    before = tree(sandbox)
    with pytest.raises(SuspensionPreviewError, match=r"bad\.fmu: member 'resources/zeros\.bin' cannot be read: "
                                                      r"Bad CRC-32"):
        Master({"plant": fmu}, 0.01)
    assert tree(sandbox) == before


def test_an_interrupt_while_unpacking_leaves_no_folder(fmu_dir, sandbox, monkeypatch):
    from suspension_preview.fmi.master import Master

    fmu = crafted_fmu(fmu_dir, sandbox / "plant.fmu")
    read = zipfile.ZipExtFile.read
    calls = []

    def interrupted(self, *args):
        calls.append(1)
        if len(calls) == 20:
            raise KeyboardInterrupt
        return read(self, *args)

    monkeypatch.setattr(zipfile.ZipExtFile, "read", interrupted)
    before = tree(sandbox)
    with pytest.raises(KeyboardInterrupt):
        Master({"plant": fmu}, 0.01)
    assert len(calls) == 20 and tree(sandbox) == before


def test_a_full_disk_names_the_file(loop_ssp, sandbox, monkeypatch, capsys):
    """``No space left on device`` (raised here by the result writer's JSON dump) names the file it was writing."""
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("suspension_preview.reports.files.json.dump", full)
    assert main(["run", "--system", str(loop_ssp), "--out", str(sandbox / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert re.fullmatch(rf"suspension-preview run: error: {os.strerror(errno.ENOSPC)}: \S*summary\.tmp", err), err
