"""abs-sim: results, files, and clear errors with exit code 2 (no traceback)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.cli import main


def test_run_prints_results_and_writes_series_and_plots(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            [
                "--road",
                "wet_jennite",
                "--speed",
                "10",
                "--target",  # the paper's controller, told the road: the paper's numbers
                "paper",
                "--out",
                str(tmp_path),
                "--json",
                str(tmp_path / "s.json"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "with controller: stopped in 14.3" in out and "without controller: stopped in 20.7" in out
    assert "slip RMS error" in out and "reduction: distance 30." in out
    csv = tmp_path / "wet_jennite_10mps_smc_ideal.csv"
    header = csv.read_text().splitlines()[0].split(",")
    assert {"time_s", "speed_mps", "slip_FL", "pressure_pa_RR", "voltage_cmd_v_FR"} <= set(header)
    for png in ("wet_jennite_10mps_smc_ideal.png", "wet_jennite_10mps_smc_ideal_distance.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_npz_and_no_controller(tmp_path: Path) -> None:
    assert (
        main(
            [
                "--speed",
                "10",
                "--no-controller",
                "--no-compare",
                "--no-plots",
                "--format",
                "npz",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data = np.load(tmp_path / "dry_asphalt_10mps_noabs_ideal.npz")
    assert data["wheel_speed_radps"].shape[1] == 4
    assert data["slip"][-2].min() > 0.99  # wheels locked without ABS (last sample: standstill)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--road", "lava"], "unknown road 'lava'"),
        (["--speed", "-5"], "expected a finite number (m/s) within (0, 70]"),
        (["--speed", "abc"], "'abc': expected a finite number"),
        (["--road", "/nonexistent/surface.toml"], "surface file not found"),
        (["--sensing", "psychic"], "invalid choice"),
    ],
)
def test_bad_input_exits_2_with_a_message_and_no_traceback(args: list[str], message: str) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "sim.cli", *args, "--no-plots", "--out", "/tmp/abs-sim-bad"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert message in r.stderr
    assert "Traceback" not in r.stderr


def test_unreadable_surface_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe not toml")
    r = subprocess.run(
        [sys.executable, "-m", "sim.cli", "--road", str(bad), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "cannot read surface file" in r.stderr and "Traceback" not in r.stderr
