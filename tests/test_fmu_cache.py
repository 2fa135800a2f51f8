"""Where the FMUs are built by default (the per-user cache, not the working folder), and the lines a build
prints on stderr (only when something is built)."""

import re
import shutil
from pathlib import Path

import pytest

from suspension_preview.commands.cli import main
from suspension_preview.fmi import build, native
from suspension_preview.fmi.system import ensure_family

SHORT = '[road]\nprofile = "bump"\nbump_start = 0.1\n[simulation]\nduration = 0.2\n'


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(folder))
    return folder / "suspension-preview"


def test_the_default_folders_are_in_the_xdg_cache(cache):
    assert build.cache_dir() == cache
    assert build.default_dir() == cache / "fmu"
    assert native.default_dir() == cache / "fmu-native"


@pytest.mark.parametrize("value", [None, "", "relative/cache"], ids=["unset", "empty", "relative"])
def test_without_an_absolute_xdg_cache_home_it_is_dot_cache_in_home(tmp_path, monkeypatch, value):
    monkeypatch.setenv("HOME", str(tmp_path))
    if value is None:
        monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    else:
        monkeypatch.setenv("XDG_CACHE_HOME", value)
    assert build.default_dir() == tmp_path / ".cache" / "suspension-preview" / "fmu"


def _copy_build(fmu_dir, folder, calls):
    """A stand-in for build_all: the session's FMUs copied into ``folder`` with their stamp (the same sources)."""
    calls.append(Path(folder))
    shutil.copytree(fmu_dir, folder, dirs_exist_ok=True)
    return build.fmu_paths(folder)


def test_run_builds_into_the_cache_and_writes_only_its_results_in_the_working_folder(tmp_path, cache, fmu_dir,
                                                                                     monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    (work / "short.toml").write_text(SHORT)
    monkeypatch.chdir(work)
    calls = []
    monkeypatch.setattr(build, "build_all", lambda folder: _copy_build(fmu_dir, folder, calls))
    assert main(["run", "short.toml"]) == 0
    assert calls == [cache / "fmu"]
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"building the FMUs into {cache / 'fmu'} (a few seconds)"
    assert re.fullmatch(r"built the FMUs in [0-9]+\.[0-9] s", err[1]), err
    assert err[2] == f"building the compiled step loop into {cache / 'stepper'} (about 1 s)"  # the master's
    assert re.fullmatch(r"built the compiled step loop in [0-9]+\.[0-9] s", err[3]), err
    assert len(err) == 4
    assert sorted(p.relative_to(work).as_posix() for p in work.iterdir()) == ["results", "short.toml"]
    assert sorted(p.name for p in (work / "results").iterdir()) == ["short"]  # no build/, no short.lock
    assert main(["run", "short.toml"]) == 0  # built: nothing is built, nothing said
    assert calls == [cache / "fmu"] and capsys.readouterr().err == ""


def test_the_native_build_says_so_and_an_up_to_date_one_says_nothing(cache, monkeypatch, capsys):
    calls = []

    def copy(folder):  # what ensure_native_built looks at: the three files and the stamp of these sources
        calls.append(Path(folder))
        Path(folder).mkdir(parents=True, exist_ok=True)  # the folder holds the build lock
        for path in native.native_paths(folder).values():
            path.write_bytes(b"")
        (Path(folder) / "sources.sha256").write_text(native.sources_digest() + "\n")
        return native.native_paths(folder)

    monkeypatch.setattr(native, "build_all_native", copy)
    paths = ensure_family("native", progress=True)
    assert calls == [cache / "fmu-native"] and all(p.parent == cache / "fmu-native" for p in paths.values())
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"building the native FMUs into {cache / 'fmu-native'} (about 20 s)"
    assert re.fullmatch(r"built the native FMUs in [0-9]+\.[0-9] s", err[1]) and len(err) == 2
    ensure_family("native", progress=True)
    assert len(calls) == 1 and capsys.readouterr().err == ""


def test_an_explicit_fmu_dir_is_used_as_it_is(tmp_path, cache, fmu_dir, monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(build, "build_all", lambda folder: _copy_build(fmu_dir, folder, calls))
    ensure_family("python", tmp_path / "mine", progress=True)
    assert calls == [tmp_path / "mine"] and not cache.exists()
    assert capsys.readouterr().err.splitlines()[0] == f"building the FMUs into {tmp_path / 'mine'} (a few seconds)"


def test_a_library_build_prints_nothing_unless_asked(tmp_path, fmu_dir, monkeypatch, capsys):
    monkeypatch.setattr(build, "build_all", lambda folder: _copy_build(fmu_dir, folder, []))
    build.ensure_built(tmp_path / "quiet")
    assert capsys.readouterr().err == ""
