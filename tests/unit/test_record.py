"""Provenance recorded with every result: the source revision."""

import subprocess
from pathlib import Path

import riskmpc
from riskmpc.records import run_dir as record
from riskmpc.records.run_dir import source_revision, versions


def test_source_revision_names_the_checked_out_commit():
    src = Path(riskmpc.__file__).resolve().parent
    head = subprocess.run(
        ["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True
    )
    if head.returncode != 0:  # an installed wheel: nothing to compare with
        assert source_revision() == "unknown"
        return
    revision = source_revision()
    assert revision.removesuffix("+dirty") == head.stdout.strip()
    assert versions()["riskmpc_source"] == revision


def test_source_revision_is_unknown_without_git(monkeypatch):
    monkeypatch.setenv("PATH", "")
    assert source_revision() == "unknown"


def _git(repo: Path, *args: str) -> str:
    done = subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(repo), *args],
        capture_output=True,
        text=True,
        check=True,
    )
    return done.stdout.strip()


def test_source_revision_marks_changed_tracked_package_files_dirty(tmp_path, monkeypatch):
    """In a throwaway repository laid out like ours: only tracked changes to the package count."""
    package = tmp_path / "src" / "riskmpc"
    (package / "records").mkdir(parents=True)
    (package / "records" / "run_dir.py").write_text("# stand-in\n")
    (package / "agent.py").write_text("# stand-in\n")
    (tmp_path / "README.md").write_text("readme\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "commit", "-q", "-m", "first")
    commit = _git(tmp_path, "rev-parse", "HEAD")
    monkeypatch.setattr(record, "__file__", str(package / "records" / "run_dir.py"))
    assert source_revision() == commit
    (package / "scratch.py").write_text("untracked\n")
    (tmp_path / "README.md").write_text("edited outside the package\n")
    assert source_revision() == commit
    (package / "agent.py").write_text("# edited, outside records/ but in the package\n")
    assert source_revision() == f"{commit}+dirty"
    _git(tmp_path, "commit", "-q", "-am", "second")
    assert source_revision() == _git(tmp_path, "rev-parse", "HEAD") != commit
