"""Duplicate-code scan of the product's source (issue 13): no copied or same-shape runs but deliberate ones.

:mod:`tools.dupscan` hands pylint's ``symilar`` the *shape* of every Python and C file below controller/,
plant_sim/, sim/ and dbc/ (names, numbers and strings abstracted; comments, docstrings, imports and pure
declarations passed over), so a renamed copy counts as a copy.  A pair that is there on purpose says so at
both places with a comment ``deliberate duplicate: <reason>``.
"""

from __future__ import annotations

from pathlib import Path

from tools.dupscan import ROOT, Pair, scan, source_files

FUNC = '''
def {name}(values: list[float], limit_v: float) -> float:
    {marker}
    total = 0.0
    for {item} in values:
        if {item} > limit_v:
            total += {item} - limit_v
        elif {item} < -limit_v:
            total -= {item} + limit_v
    return total * 0.5
'''

C_FUNC = '''
static double {name}(const double *v, unsigned n, double lim)
{{
    double total = 0.0;
    unsigned i;
    for (i = 0u; i < n; i++) {{
        if (v[i] > lim) {{
            total += v[i] - lim;
        }} else if (v[i] < -lim) {{
            total -= v[i] + lim;
        }}
    }}
    return total * 0.5;
}}
'''


def _scan(tmp_path: Path, files: dict[str, str]) -> list[Pair]:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    return scan(tmp_path, sorted(tmp_path / n for n in files))


def test_the_source_tree_has_no_duplicates_but_the_deliberate_ones() -> None:
    files = source_files(ROOT)
    assert {f.relative_to(ROOT).parts[0] for f in files} == {"controller", "plant_sim", "sim", "dbc"}
    assert any(f.suffix == ".c" for f in files) and any(f.suffix == ".py" for f in files)
    pairs = scan(ROOT, files)
    undeclared = [str(p) for p in pairs if not p.deliberate]
    assert not undeclared, ("copied or same-shape runs (share the code, or mark both places "
                            "'# deliberate duplicate: <reason>'):\n" + "\n".join(undeclared))
    # the ECU's own Burckhardt curve is the known deliberate one: found, and excused by its comments
    assert any(p.deliberate and {p.a.path, p.b.path} == {"controller/core/params.py", "plant_sim/tyre.py"}
               for p in pairs)


def test_a_copy_and_a_renamed_copy_are_found(tmp_path: Path) -> None:
    pairs = _scan(tmp_path, {
        "a.py": FUNC.format(name="excess", item="x", marker="pass"),
        "b.py": "X = 1\n" + FUNC.format(name="excess", item="x", marker="pass"),  # a copy
        "c.py": FUNC.format(name="overshoot_v", item="v", marker="pass"),  # the same shape, other names
    })
    assert {(p.a.path, p.b.path) for p in pairs} == {("a.py", "b.py"), ("a.py", "c.py"), ("b.py", "c.py")}
    assert not any(p.deliberate for p in pairs)
    a_b = next(p for p in pairs if (p.a.path, p.b.path) == ("a.py", "b.py"))
    assert (a_b.a.first, a_b.b.first) == (2, 3)  # line numbers of the originals


def test_the_marker_must_stand_at_both_places(tmp_path: Path) -> None:
    marked = FUNC.format(name="excess", item="x", marker="# deliberate duplicate: the test says why")
    one = _scan(tmp_path, {"a.py": marked, "b.py": FUNC.format(name="f", item="y", marker="pass")})
    assert len(one) == 1 and not one[0].deliberate
    both = _scan(tmp_path, {"a.py": marked, "b.py": marked.replace("excess", "g")})
    assert len(both) == 1 and both[0].deliberate
    no_reason = marked.replace("the test says why", "")
    bare = _scan(tmp_path, {"a.py": no_reason, "b.py": no_reason})
    assert len(bare) == 1 and not bare[0].deliberate


def test_c_copies_are_found_and_declarations_are_not_logic(tmp_path: Path) -> None:
    pairs = _scan(tmp_path, {"a.c": C_FUNC.format(name="excess"), "b.c": C_FUNC.format(name="overshoot")})
    assert len(pairs) == 1 and (pairs[0].a.path, pairs[0].b.path) == ("a.c", "b.c")
    fields = "".join(f"    speed_{i}_mps: float = {i}.0\n" for i in range(12))
    enums = "".join(f"    MEMBER_{i} = {i}\n" for i in range(12))
    assert _scan(tmp_path, {"a.py": f"class A:\n{fields}", "b.py": f"class B:\n{fields}\n\nclass C:\n{enums}",
                            "a.c": "".join(f"real_t x{i};\n" for i in range(12)), "b.c": ""}) == []
