"""The planted-bug tool (``python -m tools.mutants``): its table in docs/testing.md is its mutant list, every
mutant still applies, and one cheap mutant is planted and caught here (all of them take minutes)."""

from __future__ import annotations

from pathlib import Path

from tools import mutants

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_table_rows_are_the_tools_mutants_all_caught() -> None:
    rows = mutants.doc_rows()
    assert list(rows) == [m.id for m in mutants.MUTANTS], "run python -m tools.mutants --write-doc"
    for m in mutants.MUTANTS:
        r = rows[m.id]
        assert (r["area"], r["bug"], r["path"]) == (m.area, m.bug, m.path), m.id
        assert r["tests"] == ", ".join(f"`{t}`" for t in m.tests), m.id
        assert r["result"] == "caught", (m.id, r)
        assert any(r["caught_by"].startswith(t.split("::")[0]) for t in m.tests), (m.id, r["caught_by"])
    assert len(mutants.MUTANTS) >= 17 and {m.area for m in mutants.MUTANTS} >= {
        "core", "codec", "E2E", "supervision", "plant"}


def test_every_mutant_still_applies_to_the_tree() -> None:
    for m in mutants.MUTANTS:
        assert (ROOT / m.path).read_text().count(m.old) == 1, f"{m.id}: update its text in tools/mutants.py"
        assert m.old != m.new and all((ROOT / t.split("::")[0]).is_file() for t in m.tests), m.id


def test_one_mutant_is_planted_in_a_copy_and_caught() -> None:
    m = next(x for x in mutants.MUTANTS if x.id == "arm-without-edge")
    before = (ROOT / m.path).read_text()
    r = mutants.run_one(m)
    assert r["result"] == "caught", r
    assert str(r["caught_by"]).startswith("tests/test_activation.py::"), r
    assert (ROOT / m.path).read_text() == before  # planted in the copy only
