"""common.cli and common.outputs: the one-line error contract, pre-run output checks, atomic writes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from common import cli, outputs


def test_parser_error_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    ap = cli.ArgumentParser(prog="abs-x")
    ap.add_argument("--speed", type=float, required=True)
    with pytest.raises(SystemExit) as exc:
        ap.parse_args(["--speed", "fast"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("abs-x: error: ") and "fast" in err


def test_run_maps_usage_error_and_bug(capsys: pytest.CaptureFixture[str]) -> None:
    def bad_input() -> int:
        raise cli.UsageError("--json out/x.json: cannot\nwrite")

    assert cli.run(bad_input, "abs-x") == 2
    err = capsys.readouterr().err
    assert err == "abs-x: error: --json out/x.json: cannot write\n"

    def bug() -> int:
        raise ZeroDivisionError("boom")

    assert cli.run(bug, "abs-x") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError: boom" in err
    report = Path(err.rsplit("full report: ", 1)[1].rstrip(")\n"))
    try:
        assert "Traceback" in report.read_text() and "ZeroDivisionError" in report.read_text()
    finally:
        report.unlink()


def test_check_output_file_creates_nothing(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "result.json"
    assert outputs.check_output_file(target, "--json", (".json",)) == target
    assert list(tmp_path.iterdir()) == []  # the probe left nothing, the folders are not made yet
    with pytest.raises(cli.UsageError, match="unsupported file type"):
        outputs.check_output_file(tmp_path / "r.txt", "--json", (".json",))
    with pytest.raises(cli.UsageError, match="is a folder"):
        outputs.check_output_file(tmp_path, "--json")
    (tmp_path / "file").write_text("x")
    with pytest.raises(cli.UsageError, match="not a folder"):
        outputs.check_output_file(tmp_path / "file" / "r.json", "--json")
    with pytest.raises(cli.UsageError, match="cannot write"):  # read-only file system, even for root
        outputs.check_output_file("/proc/piezo-abs-test/r.json", "--json")


def test_check_output_dir(tmp_path: Path) -> None:
    assert outputs.check_output_dir(tmp_path / "new" / "plots") == tmp_path / "new" / "plots"
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "f").write_text("x")
    with pytest.raises(cli.UsageError, match="not a folder"):
        outputs.check_output_dir(tmp_path / "f")


def test_child_path_stays_inside(tmp_path: Path) -> None:
    assert outputs.child_path(tmp_path, "run1.csv") == tmp_path / "run1.csv"
    for name in ("../x.csv", "/etc/passwd", "a/b.csv", "..", ""):
        with pytest.raises(cli.UsageError):
            outputs.child_path(tmp_path, name)


def test_atomic_write_leaves_no_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "out" / "r.json"
    outputs.atomic_write_text(target, "one\n")
    assert target.read_text() == "one\n"
    with pytest.raises(RuntimeError), outputs.atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert target.read_text() == "one\n"
    assert sorted(os.listdir(target.parent)) == ["r.json"]


def test_number_type_refuses_nan_inf_and_out_of_range() -> None:
    import argparse

    dur = cli.number(0.0, lo_open=True, unit="s")
    assert dur("0.5") == 0.5 and dur("1e3") == 1000.0
    for bad in ("nan", "inf", "-inf", "0", "-1", "x", ""):
        with pytest.raises(argparse.ArgumentTypeError, match=r"expected a finite number \(s\) > 0"):
            dur(bad)
    n = cli.number(1, 99, integer=True)
    assert n("7") == 7 and n("0x10") == 16 and n("010") == 10
    for bad in ("1.5", "0", "100", "nan"):
        with pytest.raises(argparse.ArgumentTypeError, match=r"expected an integer within \[1, 99\]"):
            n(bad)
    assert cli.number(0.0, inf=True)("inf") == float("inf")
    assert (dur.arg_kind, dur.lo, dur.lo_open, dur.hi) == ("number", 0.0, True, None)  # type: ignore[attr-defined]


def test_path_types_check_while_parsing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ap = cli.ArgumentParser(prog="abs-x")
    ap.add_argument("--scenario", type=cli.input_file("scenario file"))
    ap.add_argument("--json", type=outputs.output_file((".json",)))
    ap.add_argument("--out", type=outputs.output_dir())
    (tmp_path / "s.toml").write_text("")
    ns = ap.parse_args(["--scenario", str(tmp_path / "s.toml"), "--json", str(tmp_path / "a" / "r.json"),
                        "--out", str(tmp_path / "o")])
    assert ns.json == tmp_path / "a" / "r.json" and ns.out == tmp_path / "o"
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]  # nothing created by the checks
    for argv, message in ((["--scenario", str(tmp_path / "no.toml")], "scenario file not found"),
                          (["--scenario", str(tmp_path)], "is not a file"),
                          (["--json", str(tmp_path / "r.txt")], "unsupported file type '.txt'"),
                          (["--out", str(tmp_path / "s.toml")], "exists and is not a folder")):
        with pytest.raises(SystemExit):
            ap.parse_args(argv)
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
