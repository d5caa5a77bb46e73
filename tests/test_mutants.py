"""The planted-bug tool (``python -m tools.mutants``): its table in docs/testing.md is its mutant list, every
mutant still applies, and one cheap mutant is planted and caught here (all of them take minutes)."""

from __future__ import annotations

from pathlib import Path

import pytest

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


def _toy_tree(root: Path, test_body: str) -> None:
    """A tree for run_one: ``toy_mod.py`` (VALUE = 1) and one test file."""
    (root / "tests").mkdir(parents=True)
    (root / "toy_mod.py").write_text("VALUE = 1\n")
    (root / "tests" / "test_toy.py").write_text(test_body)


TOY = mutants.Mutant("toy", "core", "VALUE 2", "toy_mod.py", "VALUE = 1", "VALUE = 2", ("tests/test_toy.py",))


def test_the_copy_is_imported_alone_and_a_real_catch_is_caught(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """No editable-install finder in the test process (it would hand the copy this tree's compiled
    extensions); the mutant's catch passes without the mutant, so it counts."""
    _toy_tree(tmp_path, "import sys\n\nimport toy_mod\n\n\n"
                        "def test_isolated():\n"
                        "    finders = [getattr(f, '__name__', '') for f in sys.meta_path]\n"
                        "    assert '_EditableFinder' not in finders\n"
                        "\n\ndef test_value():\n    assert toy_mod.VALUE == 1\n")
    monkeypatch.setattr(mutants, "ROOT", tmp_path)
    r = mutants.run_one(TOY)
    assert (r["result"], r["caught_by"]) == ("caught", "tests/test_toy.py::test_value"), r


def test_a_catch_by_a_test_that_fails_anyway_proves_nothing(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    _toy_tree(tmp_path, "def test_broken():\n    assert False\n")
    monkeypatch.setattr(mutants, "ROOT", tmp_path)
    r = mutants.run_one(TOY)
    assert r["result"] == "error" and "fails without the mutant too" in str(r["detail"]), r
