"""Output files: written whole or not at all, with an ordinary file's permissions."""
import json
import os
import stat
import threading

import pytest

from palm_planner.atomic_file import replacing
from palm_planner.plan_io import write_json_atomic


def test_a_written_file_has_the_permissions_the_umask_gives(tmp_path):
    old = os.umask(0o022)
    try:
        write_json_atomic(tmp_path / "plan.json", {"a": 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "plan.json").stat().st_mode) == 0o644
    assert json.loads((tmp_path / "plan.json").read_text()) == {"a": 1}


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text("old\n")
    with pytest.raises(TypeError):
        write_json_atomic(target, {"not json": object()})
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_an_interrupted_writer_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with replacing(tmp_path / "movie.gif") as tmp:
            open(tmp, "w").write("half")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_pipe_or_device_is_written_in_place_not_renamed_over(tmp_path):
    """`--out /dev/null` as root replaced /dev/null itself with a plan file (a rename over a
    device); a named pipe stands in for it here."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    write_json_atomic(fifo, {"a": 1})
    reader.join(10)
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and json.loads(got[0]) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def test_a_symbolic_link_stays_one_and_the_file_it_names_is_replaced(tmp_path):
    (tmp_path / "plans").mkdir()
    real, link = tmp_path / "plans" / "plan.json", tmp_path / "latest.json"
    real.write_text("old\n")
    link.symlink_to(real)
    write_json_atomic(link, {"a": 2})
    assert link.is_symlink() and json.loads(real.read_text()) == {"a": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest.json", "plans"]


def test_a_directory_is_refused_and_nothing_is_written(tmp_path):
    with pytest.raises(IsADirectoryError):
        write_json_atomic(tmp_path, {"a": 3})
    assert list(tmp_path.iterdir()) == []
