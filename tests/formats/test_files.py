"""Inputs must be regular files (what else they are is said, and a FIFO is never waited on);
outputs are checked before any work and written atomically."""

from __future__ import annotations

import os

import pytest

from tcover.errors import InputError
from tcover.formats.files import (
    check_input_file,
    check_output_file,
    check_output_folder,
    read_regular_bytes,
    write_bytes_atomic,
)


@pytest.fixture
def specials(tmp_path):
    """One of each kind of path that is not a readable regular file."""
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "folder").mkdir()
    (tmp_path / "loop").symlink_to("loop")
    (tmp_path / "dangling").symlink_to("nowhere")
    (tmp_path / "file").write_text("x")
    return tmp_path


@pytest.mark.parametrize("name, why", [
    ("fifo", "is a FIFO, not a regular file"),
    ("folder", "is a folder, not a file"),
    ("loop", "is a symlink loop"),
    ("dangling", "is a symlink to a missing file"),
    ("absent", "no such file"),
    ("file/below", "no such file (a folder on its path is a file)"),
])
def test_inputs_that_are_not_regular_files_say_what_they_are(specials, name, why):
    path = specials / name
    with pytest.raises(InputError) as info:
        read_regular_bytes(path)  # returns at once, even for the FIFO
    assert str(info.value) == f"{path}: {why}"
    with pytest.raises(InputError) as info:
        check_input_file(path, "terrain.file")
    assert str(info.value) == f"terrain.file: '{path}': {why}"


def test_a_device_is_not_a_regular_file():
    with pytest.raises(InputError, match=r"^/dev/null: is a character device, not a regular file$"):
        read_regular_bytes("/dev/null")


def test_a_regular_file_reads_whole(specials):
    assert read_regular_bytes(specials / "file") == b"x"
    assert check_input_file(specials / "file") == specials / "file"


@pytest.mark.parametrize("name, overwrite, why", [
    ("folder", True, "is a folder; give a file name"),
    ("fifo", True, "is a FIFO, not a regular file"),
    ("file", False, "already exists (pass --overwrite to replace it)"),
    ("absent/out.json", True, "folder '{tmp}/absent' does not exist"),
    ("file/out.json", True, "'{tmp}/file' is not a folder"),
])
def test_an_output_file_that_cannot_be_written_is_refused(specials, name, overwrite, why):
    path = specials / name
    for refuse in (lambda: check_output_file(path, overwrite),
                   lambda: write_bytes_atomic(path, b"data", overwrite=overwrite)):
        with pytest.raises(InputError) as info:
            refuse()
        assert str(info.value) == f"{path}: {why.format(tmp=specials)}"
    assert (specials / "file").read_text() == "x"
    assert sorted(p.name for p in specials.iterdir()) == ["dangling", "fifo", "file", "folder",
                                                         "loop"]


def test_an_output_in_a_folder_that_is_not_writable_is_refused(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    real = os.access  # root may write anyway; os.access is what is asked
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: str(p) != str(locked)
                        and real(p, mode, **kw))
    try:
        with pytest.raises(InputError, match=rf"^{locked}/out\.json: folder '{locked}' is not "
                           "writable$"):
            check_output_file(locked / "out.json")
        with pytest.raises(InputError, match=rf"^{locked}/a/b: folder '{locked}' is not writable$"):
            check_output_folder(locked / "a" / "b")
    finally:
        locked.chmod(0o700)


def test_an_output_folder_may_be_created_but_not_over_a_file(specials):
    assert check_output_folder(specials / "new" / "deeper") == specials / "new" / "deeper"
    assert not (specials / "new").exists()  # checked, not made
    with pytest.raises(InputError, match=r"file: is a file; give a folder$"):
        check_output_folder(specials / "file")
    with pytest.raises(InputError, match=r"file/new: '.*/file' is not a folder$"):
        check_output_folder(specials / "file" / "new")


def test_an_existing_file_is_replaced_atomically_only_with_overwrite(specials):
    write_bytes_atomic(specials / "file", b"new", overwrite=True)
    assert (specials / "file").read_bytes() == b"new"
    assert not [p for p in specials.iterdir() if p.name.endswith(".tmp")]
