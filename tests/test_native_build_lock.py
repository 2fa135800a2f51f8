"""Concurrent first uses of the native FMUs build them once: the others wait on the folder's lock and find them."""

import threading

from suspension_preview.fmi import native


def test_two_concurrent_callers_build_once(tmp_path, monkeypatch):
    built, inside, overlap = [], threading.Event(), []
    real = native.build_all_native

    def counted(out_dir=None, platforms=None):
        if inside.is_set():
            overlap.append(True)
        inside.set()
        built.append(out_dir)
        try:
            return real(out_dir, platforms=["linux64"])  # the host's platform only: the test is about the lock
        finally:
            inside.clear()

    monkeypatch.setattr(native, "build_all_native", counted)
    out = tmp_path / "native"
    results = []
    threads = [threading.Thread(target=lambda: results.append(native.ensure_native_built(out))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert len(results) == 2 and results[0] == results[1]
    assert len(built) == 1 and overlap == []
    assert all(p.is_file() for p in results[0].values())
