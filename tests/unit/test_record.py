"""Provenance recorded with every result: the source revision."""

import subprocess
from pathlib import Path

import riskmpc
from riskmpc.record import source_revision, versions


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
