"""One way to write (hrclab.experiments.io): checked targets, unique temps, units, locks."""

from __future__ import annotations

import errno
import os

import pytest

from hrclab.experiments import io


def test_device_fifo_and_folder_targets_are_refused(tmp_path):
    fifo = tmp_path / "x.csv"
    os.mkfifo(fifo)
    with pytest.raises(io.OutputError, match="it is a FIFO"):
        io.check_output_file(fifo)
    with pytest.raises(io.OutputError, match="it is a device"):
        io.check_output_file("/dev/null")
    (tmp_path / "d.csv").mkdir()
    with pytest.raises(io.OutputError, match="it is a folder"):
        io.check_output_file(tmp_path / "d.csv")
    with pytest.raises(io.OutputError, match="give a file name"):
        io.check_output_file("")
    assert fifo.exists() and not fifo.is_file()  # untouched


def test_suffix_and_parent_that_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(io.OutputError, match="is a file, not a folder"):
        io.check_output_file(tmp_path / "f" / "t.csv")
    with pytest.raises(io.OutputError, match=r"must end in \.csv or \.parquet"):
        io.check_output_file(tmp_path / "t.xlsx", suffixes=(".csv", ".parquet"))
    assert io.check_output_file(tmp_path / "new" / "t.csv", suffixes=(".csv",)) == tmp_path / "new" / "t.csv"


def test_symlinks_are_followed(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    target = io.check_output_file(link)
    io.atomic_write_text(target, "new")
    assert link.is_symlink() and real.read_text() == "new"


def test_dirs_and_inputs(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(io.OutputError, match="not a folder"):
        io.check_output_dir(tmp_path / "file")
    with pytest.raises(io.OutputError, match="give a folder name"):
        io.check_output_dir("")
    with pytest.raises(io.OutputError, match="no such file"):
        io.check_input_file(tmp_path / "nope.csv")
    with pytest.raises(io.OutputError, match="not a file"):
        io.check_input_file(tmp_path)


def test_interrupted_write_leaves_old_file_and_no_temp(tmp_path):
    target = tmp_path / "t.txt"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt), io.atomic_file(target) as tmp:
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["t.txt"]


def test_two_writers_use_distinct_temps(tmp_path):
    target = tmp_path / "a.gif"
    with io.atomic_file(target) as t1, io.atomic_file(target) as t2:
        assert t1 != t2
        t1.write_text("one")
        t2.write_text("two")
    assert target.read_text() == "one"  # the outer block finishes last


def test_unit_is_all_or_nothing(tmp_path):
    prov, table = tmp_path / "t.csv.run.json", tmp_path / "t.csv"

    def boom(p):
        raise OSError(errno.EIO, "disk went away")

    with pytest.raises(OSError):
        io.write_unit([(prov, lambda p: p.write_text("{}")), (table, boom)])
    assert list(tmp_path.iterdir()) == []
    io.write_unit([(prov, lambda p: p.write_text("{}")), (table, lambda p: p.write_text("a\n"))])
    assert prov.read_text() == "{}" and table.read_text() == "a\n"


def test_full_disk_is_one_line_and_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "t.txt"
    target.write_text("old")

    def no_space(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(io.os, "replace", no_space)
    with pytest.raises(io.OutputError, match="no space left on the device; nothing was replaced"):
        io.atomic_write_text(target, "new")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["t.txt"]


def test_output_lock_refuses_a_second_run(tmp_path):
    target = tmp_path / "r.parquet"
    busy = pytest.raises(io.OutputError, match=rf"another hrclab run \(pid {os.getpid()}\)")
    with io.output_lock(target), busy, io.output_lock(target):
        pass
    with io.output_lock(target):  # released: a later run may take it
        pass
    assert list(tmp_path.iterdir()) == []


def test_a_stop_right_after_the_temporary_file_is_created_leaves_nothing(tmp_path, monkeypatch):
    """A stop signal may be raised between any two bytecodes, including the moment just after the
    temporary file exists and before its name is known to the clean-up (CI once found a stray
    ``.part`` in a cell store after a Ctrl-C). Raise it there: nothing may be left."""
    real_close = os.close
    calls = []

    def close_then_stop(fd):
        real_close(fd)
        if not calls:
            calls.append(fd)
            raise KeyboardInterrupt

    monkeypatch.setattr(os, "close", close_then_stop)
    with pytest.raises(KeyboardInterrupt), io.atomic_file(tmp_path / "r.parquet") as tmp:
        tmp.write_text("never")
    monkeypatch.undo()
    assert calls and sorted(p.name for p in tmp_path.iterdir()) == []
