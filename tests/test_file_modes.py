"""Result files get the mode the user's umask gives a new file (not mkstemp's private 0600), still atomically."""

from __future__ import annotations

import os
import stat

import numpy as np
import pandas as pd
import pytest

from orchestrator.results import new_file_mode, write_result


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o027, 0o640), (0o077, 0o600)])
def test_every_result_writer_follows_the_umask(tmp_path, umask, mode):
    from orchestrator.cosim.exchange.ssp.writer import _write_zip
    from orchestrator.report.figures import pyplot, save_figure

    data = pd.DataFrame({"time": np.arange(3) * 1e-3, "plant.x_cw": [0.0, 1e-3, 2e-3]})
    old = os.umask(umask)
    try:
        assert new_file_mode() == mode
        csv, side = write_result(data, tmp_path / "run.csv", {"scenario": "demo"})
        fig, _ = pyplot().subplots()
        png = save_figure(fig, tmp_path / "figure.png")
        zipped = _write_zip(tmp_path / "system.ssp", {"SystemStructure.ssd": b"<x/>"})
        written = [csv, side, png, zipped]
        pytest.importorskip("pyarrow")
        from orchestrator.sweep import store

        written.append(store.write_part(tmp_path / "sweep", [{"point_id": "p1", "error": None, "value": 1.0}]))
        written.append(store.consolidate(tmp_path / "sweep", ["p1"]) is not None and tmp_path / "sweep" / store.RESULTS)
    finally:
        os.umask(old)
    for path in written:
        assert _mode(path) == mode, path.name
    assert not [p for p in tmp_path.rglob(".*.tmp")]  # no temporary file left behind


def test_new_file_mode_without_proc(monkeypatch):
    import builtins

    real_open = builtins.open

    def no_proc(file, *a, **k):
        if str(file).startswith("/proc/"):
            raise OSError("no /proc here")
        return real_open(file, *a, **k)

    monkeypatch.setattr(builtins, "open", no_proc)
    old = os.umask(0o026)
    try:
        assert new_file_mode() == 0o640
        assert os.umask(0o026) == 0o026  # the umask is left as it was
    finally:
        os.umask(old)
