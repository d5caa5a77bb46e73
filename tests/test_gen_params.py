"""The board's generated calibration header (python -m controller.core.gen_params) matches Python bit for bit.

Each header is compiled with the board's warning flags in the double and the float build; a generated C
program prints every field of ``ABS_CORE_PARAMS`` as a hexadecimal float, which must equal the Python
calibration (double) or its round-to-nearest float value (the bits the host float32 extension holds). A
native build of the board's C with the header then replays a closed-loop stop and must give the host
extensions' commands word for word: the generated header and the host path are the same calibration.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from controller.core import backend, gen_params
from controller.core.backend import INT_FIELDS, PARAM_FIELDS, param_values
from controller.core.types import Inputs
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantCommand, PlantSample
from plant_sim.tyre import get_surface
from sim.offline import fill_inputs

C_DIR = Path(gen_params.__file__).resolve().parent / "c"
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion",
          "-Wpedantic", "-Werror"]
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _compile(tmp: Path, header: str, main: str, real_float: bool, name: str) -> Path:
    (tmp / "abs_core_params.h").write_text(header)
    src = tmp / f"{name}.c"
    src.write_text(main)
    exe = tmp / name
    sources = [str(src), str(C_DIR / "abs_core.c")]
    macros = []
    if real_float:
        sources.append(str(C_DIR / "abs_expf.c"))
        macros = ["-DABS_CORE_REAL_FLOAT"]
    res = subprocess.run(["gcc", *CFLAGS, *macros, "-I", str(tmp), "-I", str(C_DIR), *sources, "-o", str(exe),
                          "-lm"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return exe


def _print_program() -> str:
    lines = ["#include <stdio.h>", '#include "abs_core_params.h"', "int main(void)", "{"]
    for name in PARAM_FIELDS:
        if name in INT_FIELDS:
            lines.append(f'    (void)printf("%lu\\n", (unsigned long)ABS_CORE_PARAMS.{name});')
        else:
            lines.append(f'    (void)printf("%a\\n", (double)ABS_CORE_PARAMS.{name});')
    lines += ["    return 0;", "}", ""]
    return "\n".join(lines)


def test_the_header_in_the_tree_is_current() -> None:
    """controller/core/c/abs_core_params.h is what the generator writes for the default calibration."""
    cmd = gen_params.command_line("dry_asphalt", "realistic", 1e-3)
    want = gen_params.render(gen_params.calibration(), cmd)
    assert gen_params.DEFAULT_HEADER.read_text() == want, (
        "regenerate: python -m controller.core.gen_params -o controller/core/c/abs_core_params.h")


@needs_gcc
@pytest.mark.parametrize("real_float", [False, True], ids=["double", "float"])
@pytest.mark.parametrize(("road", "sensing"), [("dry_asphalt", "realistic"), ("wet_asphalt", "ideal"),
                                               ("wet_jennite", "realistic")])
def test_header_matches_python_bit_for_bit(tmp_path: Path, road: str, sensing: str, real_float: bool) -> None:
    p = gen_params.calibration(road, sensing)
    header = gen_params.render(p, gen_params.command_line(road, sensing, 1e-3))
    exe = _compile(tmp_path, header, _print_program(), real_float, "print_params")
    res = subprocess.run([str(exe)], capture_output=True, text=True, check=True, timeout=60)
    printed = res.stdout.split()
    assert len(printed) == len(PARAM_FIELDS)
    for name, text, value in zip(PARAM_FIELDS, printed, param_values(p), strict=True):
        if name in INT_FIELDS:
            assert int(text) == value, name
        else:
            want = f32(value) if real_float else value
            assert struct.pack("<d", float.fromhex(text)) == struct.pack("<d", want), name
    name = "c_f32" if real_float else "c"
    if backend.available(name):  # the host extension holds the same bits
        mod = backend.core(name).module
        assert mod is not None
        held = mod.Params(param_values(p)).values()
        for field, text, v in zip(PARAM_FIELDS, printed, held, strict=True):
            assert (int(text) if field in INT_FIELDS else float.fromhex(text)) == v, field


REPLAY_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include "abs_core_params.h"

static real_t rd(void)
{
    char buf[64];
    if (scanf("%63s", buf) != 1) {
        exit(2);
    }
    return (real_t)strtod(buf, NULL);
}

int main(void)
{
    abs_core_state_t s;
    abs_core_inputs_t in;
    abs_core_outputs_t out;
    unsigned n;
    unsigned i;
    unsigned k;
    abs_core_init(&s);
    if (scanf("%u", &n) != 1) {
        return 2;
    }
    for (k = 0u; k < n; k++) {
        for (i = 0u; i < 4u; i++) { in.wheel_speed_radps[i] = rd(); }
        for (i = 0u; i < 4u; i++) { in.brake_pressure_pa[i] = rd(); }
        for (i = 0u; i < 4u; i++) { in.stack_voltage_v[i] = rd(); }
        for (i = 0u; i < 4u; i++) { in.true_slip_rate_per_s[i] = rd(); }
        in.accel_mps2 = rd();
        in.master_pressure_pa = rd();
        in.true_speed_mps = rd();
        for (i = 0u; i < 4u; i++) { in.wheel_speed_valid[i] = (uint8_t)rd(); }
        for (i = 0u; i < 4u; i++) { in.pressure_valid[i] = (uint8_t)rd(); }
        in.accel_valid = (uint8_t)rd();
        in.master_valid = (uint8_t)rd();
        in.pedal_pressed = (uint8_t)rd();
        in.truth_valid = (uint8_t)rd();
        abs_core_step(&ABS_CORE_PARAMS, &s, &in, &out);
        for (i = 0u; i < 4u; i++) {
            (void)printf("%a %u ", (double)out.voltage_v[i], (unsigned)out.modulate[i]);
        }
        (void)printf("\n");
    }
    return 0;
}
"""
_ORDER = ("wheel_speed_radps", "brake_pressure_pa", "stack_voltage_v", "true_slip_rate_per_s", "accel_mps2",
          "master_pressure_pa", "true_speed_mps", "wheel_speed_valid", "pressure_valid", "accel_valid",
          "master_valid", "pedal_pressed", "truth_valid")


@needs_gcc
@pytest.mark.parametrize("real_float", [False, True], ids=["double", "float"])
def test_board_build_with_the_header_replays_like_the_host_extension(tmp_path: Path,
                                                                     real_float: bool) -> None:
    """A recorded stop (dry asphalt, 20 m/s, realistic sensing) through the natively built board C with the
    generated header, and through the host extension: the same command words every period."""
    name = "c_f32" if real_float else "c"
    if not backend.available(name):
        pytest.skip(backend.unavailable_reason(name))
    c = backend.core(name)
    p = gen_params.calibration("dry_asphalt", "realistic")
    exe = _compile(tmp_path, gen_params.render(p, "test"), REPLAY_MAIN, real_float, "replay")
    plant = Plant(PlantParams(), get_surface("dry_asphalt"), 20.0, ideal_sensors=False, seed=3)
    cp, st, inp, out = c.params(p), c.State(), c.Inputs(), c.Outputs()
    sample, cmd, rec = PlantSample(), PlantCommand(), Inputs()
    lines: list[str] = []
    want: list[str] = []
    n = 0
    while not plant.stopped and n < 4000:
        plant.sample(sample)
        fill_inputs(sample, rec, truth=False)
        fill_inputs(sample, inp, truth=False)
        c.step(cp, st, inp, out)
        fields: list[str] = []
        for attr in _ORDER:
            v = getattr(rec, attr)
            vals = list(v) if not isinstance(v, float | int) else [v]
            fields += [float.hex(float(x)) for x in vals]
        lines.append(" ".join(fields))
        want.append(" ".join(f"{float.hex(out.voltage_v[i])} {out.modulate[i]}" for i in range(4)))
        for i in range(4):
            cmd.voltage_v[i] = out.voltage_v[i]
            cmd.modulate[i] = out.modulate[i] != 0
        plant.step(cmd)
        n += 1
    res = subprocess.run([str(exe)], input=f"{n}\n" + "\n".join(lines) + "\n", capture_output=True, text=True,
                         timeout=120, check=True)
    got = [" ".join(f"{float.hex(float.fromhex(a))} {m}" for a, m in zip(row.split()[::2], row.split()[1::2],
                                                                          strict=True))
           for row in res.stdout.strip().splitlines()]
    assert n > 1000 and got == want
