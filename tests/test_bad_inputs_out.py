"""``--out`` safety: checked before any work, marker file, --force, umask permissions, signal clean-up."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import textwrap

import pytest

from irod_mb.cli import main
from irod_mb.outdir import MARKER, OutputDirError, check_out_dir, staged_dir

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _tree(base: pathlib.Path) -> dict:
    return {str(p.relative_to(base)): (p.read_bytes() if p.is_file() else None) for p in sorted(base.rglob("*"))}


@pytest.fixture
def umask():
    """Set a umask for one test (restored afterwards)."""
    old = os.umask(0o022)
    os.umask(old)

    def set_(mask):
        os.umask(mask)
    yield set_
    os.umask(old)


def test_check_refuses_a_file_and_a_foreign_folder_but_not_a_result_folder(tmp_path):
    f = tmp_path / "draft.txt"
    f.write_text("precious")
    with pytest.raises(OutputDirError, match="not a directory"):
        check_out_dir(f)
    with pytest.raises(OutputDirError, match="not a directory"):
        check_out_dir(f, force=True)                 # --force never replaces a file
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "a.txt").write_text("x")
    with pytest.raises(OutputDirError, match="--force"):
        check_out_dir(mine)
    assert check_out_dir(mine, force=True) == mine
    (mine / MARKER).write_text("{}")
    assert check_out_dir(mine) == mine               # an earlier irod run wrote it
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_out_dir(empty) == empty             # nothing to lose
    assert f.read_text() == "precious" and (mine / "a.txt").read_text() == "x"


def test_check_creates_nothing_and_refuses_a_file_parent(tmp_path):
    deep = tmp_path / "a" / "b" / "c"
    assert check_out_dir(deep) == deep
    assert list(tmp_path.iterdir()) == []            # the write probe is removed, no parents created
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputDirError, match="is a file"):
        check_out_dir(tmp_path / "f" / "x" / "out")


def test_check_refuses_an_unwritable_location(tmp_path):
    if os.geteuid() == 0:                            # root writes anywhere mode bits allow nothing
        with pytest.raises(OutputDirError, match="cannot write"):
            check_out_dir("/proc/irod-out")
        return
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputDirError, match="cannot write"):
            check_out_dir(ro / "out")
    finally:
        ro.chmod(0o755)


def test_out_containing_the_inputs_is_refused_even_with_force(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OutputDirError, match="working directory"):
        check_out_dir(tmp_path, force=True)
    inp = tmp_path / "in" / "p.toml"
    with pytest.raises(OutputDirError, match="input file"):
        check_out_dir(tmp_path / "in", force=True, inputs=[inp])


def test_staged_dir_writes_marker_and_replaces_the_old_result(tmp_path):
    out = tmp_path / "res"
    with staged_dir(out, {"case": "t"}) as tmp:
        (tmp / "a.txt").write_text("one")
    assert (out / MARKER).is_file() and (out / "a.txt").read_text() == "one"
    with staged_dir(out) as tmp:
        (tmp / "b.txt").write_text("two")
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "b.txt"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]     # no temporary or old folder left
    check_out_dir(out)                                                # a later run may replace it


def test_failed_write_leaves_the_old_result_and_nothing_else(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "old.txt").write_text("old")
    before = _tree(tmp_path)
    with pytest.raises(RuntimeError), staged_dir(out) as tmp:
        (tmp / "half.txt").write_text("partial")
        raise RuntimeError("figure failed")
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("mask, dmode, fmode", [(0o022, 0o755, 0o644), (0o027, 0o750, 0o640)])
def test_result_files_get_the_users_umask(tmp_path, umask, mask, dmode, fmode):
    from viz._files import write_text_atomic

    umask(mask)
    out = tmp_path / "res"
    with staged_dir(out) as tmp:
        write_text_atomic(tmp / "report.html", "<html></html>")     # mkstemp alone gives 0600
        (tmp / "results.json").write_text("{}")
    assert out.stat().st_mode & 0o777 == dmode                       # mkdtemp alone gives 0700
    for name in ("report.html", "results.json", MARKER):
        assert (out / name).stat().st_mode & 0o777 == fmode, name


_WRITER = textwrap.dedent("""
    import sys, time, pathlib
    from irod_mb.outdir import staged_dir
    out = pathlib.Path(sys.argv[1])
    with staged_dir(out) as tmp:
        (tmp / "results.json").write_text("{}")
        print("ready", flush=True)
        time.sleep(60)
""")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_during_the_write_removes_the_temporary_folder(tmp_path, sig):
    out = tmp_path / "res"
    out.mkdir()
    (out / MARKER).write_text("{}")
    (out / "old.txt").write_text("old")
    before = _tree(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        assert len(list(tmp_path.iterdir())) == 2                    # the temporary folder exists
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert _tree(tmp_path) == before                                  # old result intact, no leftovers


def test_cli_refuses_before_any_work(tmp_path, capsys, monkeypatch):
    import irod_mb.cases.hydraulic as H
    import irod_mb.cases.pipeline  # noqa: F401 - imported before the patch, so it keeps the real preflight
    import irod_mb.cases.preflight as PF

    def trap(*a, **k):
        raise AssertionError("work started before --out was checked")
    monkeypatch.setattr(PF, "preflight", trap)
    monkeypatch.setattr(H, "study", trap)
    f = tmp_path / "results"
    f.write_text("thesis")
    for case in ("excavator", "harvester", "hydraulic"):
        assert main(["run", case, "--quick", "--out", str(f)]) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and "not a directory" in err[0]
    assert f.read_text() == "thesis"


def test_check_flag_validates_and_writes_nothing(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "a.txt").write_text("x")
    assert main(["run", "harvester", "--quick", "--check", "--out", str(mine)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["run", "harvester", "--quick", "--check", "--force", "--out", str(mine)]) == 0
    assert "nothing computed" in capsys.readouterr().out
    assert _tree(tmp_path) == {"mine": None, "mine/a.txt": b"x"}


def test_cli_finds_the_shipped_pipelines_where_the_library_does():
    from irod_mb.cases.pipeline import pipeline_path
    from irod_mb.cli import run as R

    for case in ("harvester", "excavator"):
        assert R._pipeline_path(case) == pipeline_path(case)
