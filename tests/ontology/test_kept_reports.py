"""Reports kept on disk between commands give pyshacl's verdict on the very same bytes only.

``_kept_reports`` lets ``validate`` and ``explain`` skip pyshacl (its start and its
runs) when the documents, the domain, the shapes and the validating code are all
byte for byte what an earlier process validated (issue 20). These tests count the
real pyshacl runs: a kept report is used only for an unchanged key, and it is
exactly the report the run gave (violations and all).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from robethichor.ontology import _kept_reports, _validation, check_files, load_domain
from robethichor.ontology._validation import clear_report_cache

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "bad"
PERSONA = ROOT / "examples" / "replication" / "personas" / "A"


@pytest.fixture
def runs(tmp_path, monkeypatch) -> list[int]:
    """Reports kept under ``tmp_path``; the list grows by one per real pyshacl run."""
    monkeypatch.delenv("ROBETHICHOR_NO_CACHE", raising=False)
    counted: list[int] = []
    real = _validation._pyshacl

    def counting(data, shapes):  # noqa: ANN001, ANN202 (pyshacl's own types)
        counted.append(1)
        return real(data, shapes)

    monkeypatch.setattr(_validation, "_pyshacl", counting)
    assert _kept_reports.keep_reports_on_disk(tmp_path) == tmp_path / "reports"
    clear_report_cache()
    yield counted
    _kept_reports.keep_reports_on_disk(enabled=False)
    clear_report_cache()


def _check(path: Path) -> list:
    return check_files([("context", path)], domain=load_domain())


def test_the_same_bytes_in_a_later_process_get_the_kept_report_without_a_run(runs, tmp_path):
    bad = tmp_path / "context.ttl"
    shutil.copy(BAD / "context_typo_class.ttl", bad)
    first = _check(bad)
    assert runs == [1]
    assert any(v.severity == "Violation" for _, _, found in first for v in found)
    clear_report_cache()  # what a new process starts with
    assert _check(bad) == first
    assert runs == [1]  # read from disk, violations and messages included


def test_a_changed_byte_is_a_new_key_and_a_real_run(runs, tmp_path):
    context = tmp_path / "context.ttl"
    shutil.copy(BAD / "context_typo_class.ttl", context)
    refused = _check(context)
    clear_report_cache()
    context.write_text((ROOT / "examples" / "replication" / "airport" / "context.ttl")
                       .read_text(encoding="utf-8"), encoding="utf-8")
    fixed = _check(context)
    assert runs == [1, 1]
    assert fixed != refused
    assert not any(v.severity == "Violation" for _, _, found in fixed for v in found)


def test_another_validating_code_or_a_broken_file_is_a_miss(runs, tmp_path, monkeypatch):
    context = tmp_path / "context.ttl"
    shutil.copy(BAD / "context_typo_class.ttl", context)
    first = _check(context)
    for kept in (tmp_path / "reports").glob("*.json"):
        kept.write_text("{not json", encoding="utf-8")
    clear_report_cache()
    assert _check(context) == first
    assert runs == [1, 1]  # the broken file was not believed
    monkeypatch.setattr(_kept_reports, "_code_stamp", lambda: "an upgraded pyshacl")
    clear_report_cache()
    assert _check(context) == first
    assert runs == [1, 1, 1]


def test_no_cache_keeps_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBETHICHOR_NO_CACHE", "1")
    try:
        assert _kept_reports.keep_reports_on_disk(tmp_path) is None
        clear_report_cache()
        check_files([("profile", PERSONA / "ethic_profiles.ttl")], domain=load_domain())
        assert not (tmp_path / "reports").exists()
    finally:
        _kept_reports.keep_reports_on_disk(enabled=False)
        clear_report_cache()


def test_the_library_keeps_nothing_on_disk_unless_asked():
    assert _kept_reports.reports_folder() is None
