"""Never destroy what is not ours (issue 18, item 1).

A report folder is replaced only when it is a previous sourceseek report (its
marker file) or empty; an output file only when it holds the kind of file that
would be written. Anything else: exit 2, one line, and every byte left as it was.
"""

import os
import subprocess
import sys

import pytest

from sourceseek.core.outputs import (
    REPORT_MARKER,
    OutputExistsError,
    check_output_file,
    check_report_folder,
)


def cli(*args, cwd):
    p = subprocess.run([sys.executable, "-m", "sourceseek.cli", *args], capture_output=True,
                       text=True, cwd=cwd, timeout=300)
    return p.returncode, p.stdout, p.stderr


def snapshot(root):
    """Every path under `root` with its bytes (folders as None)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), root)] = None
        for f in filenames:
            p = os.path.join(dirpath, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, root)] = fh.read()
    return out


REPORT = ("report", "--quick", "--only", "prop1", "--no-pdf")


def test_report_refuses_a_user_folder_and_touches_nothing(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "important.txt").write_text("do not lose me\n")
    before = snapshot(tmp_path)
    code, out, err = cli(*REPORT, "--out", "mine", cwd=tmp_path)
    assert code == 2, err
    assert out == ""
    assert len(err.strip().splitlines()) == 1
    assert "not a sourceseek report" in err and "--force" in err
    assert snapshot(tmp_path) == before


def test_report_refuses_a_regular_file_and_touches_nothing(tmp_path):
    (tmp_path / "notes").write_text("my notes\n")
    before = snapshot(tmp_path)
    code, _, err = cli(*REPORT, "--out", "notes", cwd=tmp_path)
    assert code == 2, err
    assert "not a folder" in err
    assert snapshot(tmp_path) == before


def test_report_replaces_its_own_report_and_an_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    code, _, err = cli(*REPORT, "--out", "empty", cwd=tmp_path)
    assert code == 0, err
    assert (tmp_path / "empty" / REPORT_MARKER).is_file()
    (tmp_path / "empty" / "stale.txt").write_text("left by an old report\n")
    code, _, err = cli(*REPORT, "--out", "empty", cwd=tmp_path)
    assert code == 0, err
    assert not (tmp_path / "empty" / "stale.txt").exists()  # the whole old report went
    assert (tmp_path / "empty" / "report.md").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]  # no leftovers beside it


def test_report_force_replaces_a_user_folder(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "important.txt").write_text("x\n")
    code, _, err = cli(*REPORT, "--out", "mine", "--force", cwd=tmp_path)
    assert code == 0, err
    assert (tmp_path / "mine" / REPORT_MARKER).is_file()
    assert not (tmp_path / "mine" / "important.txt").exists()


def test_figure_of_another_kind_is_refused_unless_forced(tmp_path):
    (tmp_path / "path.png").write_text("not a picture\n")
    before = snapshot(tmp_path)
    args = ("simulate", "--law", "gradient", "--ic", "1", "1", "0", "--T", "1",
            "--plot", "path.png")
    code, out, err = cli(*args, cwd=tmp_path)
    assert code == 2, err
    assert out == "" and "not a PNG file" in err
    assert snapshot(tmp_path) == before
    code, _, err = cli(*args, "--force", cwd=tmp_path)
    assert code == 0, err
    assert (tmp_path / "path.png").read_bytes().startswith(b"\x89PNG")
    code, _, err = cli(*args, cwd=tmp_path)  # now it is ours: replaced without --force
    assert code == 0, err


def test_reproduce_refuses_foreign_files_before_any_work(tmp_path):
    from sourceseek.studies.sec5 import get_figure

    (tmp_path / "figs").mkdir()
    stem = get_figure("grad_quadratic").stem
    (tmp_path / "figs" / f"{stem}.pdf").write_text("my own PDF notes\n")
    before = snapshot(tmp_path)
    code, _, err = cli("reproduce", "--figure", "grad_quadratic", "--quick", "--out", "figs",
                       cwd=tmp_path)
    assert code == 2, err
    assert "not a PDF file" in err
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("content, ext, ok", [
    (b"\x89PNG\r\n\x1a\nrest", "png", True),
    (b"%PDF-1.4\n", "pdf", True),
    (b"%PDF-1.4\n", "png", False),
    (b"", "png", True),  # an empty file holds nothing to lose
    (b"<?xml version='1.0'?><svg/>", "svg", True),
    (b"hello", "svg", False),
    (b"\x00\x01binary", "csv", False),
    (b"t,z1\n0,1\n", "csv", True),
])
def test_check_output_file_by_content(tmp_path, content, ext, ok):
    p = tmp_path / f"f.{ext}"
    p.write_bytes(content)
    if ok:
        check_output_file(p)
    else:
        with pytest.raises(OutputExistsError):
            check_output_file(p)
        check_output_file(p, force=True)


def test_unknown_suffix_and_folders(tmp_path):
    (tmp_path / "f.docx").write_bytes(b"PK")
    with pytest.raises(OutputExistsError):
        check_output_file(tmp_path / "f.docx")
    (tmp_path / "d.png").mkdir()
    with pytest.raises(OutputExistsError, match="is a folder"):
        check_output_file(tmp_path / "d.png", force=True)
    check_output_file(tmp_path / "new.png")  # absent: fine


def test_check_report_folder(tmp_path):
    check_report_folder(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    check_report_folder(tmp_path / "empty")
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "report.md").write_text("x")
    with pytest.raises(OutputExistsError, match="marker"):
        check_report_folder(tmp_path / "rep")
    (tmp_path / "rep" / REPORT_MARKER).write_text("{}")
    check_report_folder(tmp_path / "rep")
