"""Output files: written whole or not at all, with an ordinary file's permissions."""
import json
import os
import stat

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
