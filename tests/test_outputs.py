"""The atomic output-directory swap shared by the hydraulic study and the case reports."""

from __future__ import annotations

import pytest

from irod_mb.cases.outputs import replace_directory


def test_new_directory_appears_whole(tmp_path):
    out = tmp_path / "sub" / "run"
    with replace_directory(out) as tmp:
        assert tmp.parent == out.parent and not out.exists()
        (tmp / "a.txt").write_text("new")
    assert (out / "a.txt").read_text() == "new"
    assert sorted(p.name for p in out.parent.iterdir()) == ["run"]


def test_existing_directory_is_replaced(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    with replace_directory(out) as tmp:
        (tmp / "a.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_failure_leaves_the_old_directory_and_no_debris(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "results.json").write_text("old")
    with pytest.raises(RuntimeError, match="boom"):
        with replace_directory(out) as tmp:
            (tmp / "results.json").write_text("half")
            raise RuntimeError("boom")
    assert (out / "results.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
