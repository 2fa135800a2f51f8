"""An SSP export that fails or is interrupted part-way leaves the file it replaces as it was and nothing beside it."""

import zipfile

import pytest

from suspension_preview.core.scenario import paper_bump
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.ssp import write_loop


@pytest.mark.parametrize("raised", [KeyboardInterrupt, OSError])
def test_an_interrupted_export_leaves_the_old_file_and_no_partial_one(fmu_dir, tmp_path, monkeypatch, raised):
    path = write_loop(tmp_path / "loop.ssp", paper_bump(), fmu_paths(fmu_dir))
    before = path.read_bytes()
    written = []

    def write_then_fail(self, filename, arcname=None, *args, **kwargs):
        written.append(arcname)
        if len(written) == 2:  # the second FMU: the archive is part-written
            raise raised("stopped")
        return original(self, filename, arcname, *args, **kwargs)

    original = zipfile.ZipFile.write
    monkeypatch.setattr(zipfile.ZipFile, "write", write_then_fail)
    with pytest.raises(raised):
        write_loop(path, paper_bump().replace({"road.speed": 10.0}), fmu_paths(fmu_dir))
    assert len(written) == 2
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["loop.ssp"]


def test_an_export_keeps_the_default_permissions(fmu_dir, tmp_path):
    """The archive is written under a name of its own, then moved: its mode is a new file's, not a temp file's."""
    path = write_loop(tmp_path / "loop.ssp", paper_bump(), fmu_paths(fmu_dir))
    plain = tmp_path / "plain"
    plain.write_bytes(b"")
    assert path.stat().st_mode == plain.stat().st_mode
