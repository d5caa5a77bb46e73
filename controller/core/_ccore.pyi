"""Type stub of the compiled controller core (controller/core/_ccore.c; also ``_ccore_f32``).

Build instances through :func:`controller.core.backend.core`.
"""

from collections.abc import Sequence

from dbc.e2e import Buffer

#: SHA-256 of the C sources this build was compiled from (controller.core.backend.c_sources_hash).
SOURCE_HASH: str
#: "float64" (``_ccore``) or "float32" (``_ccore_f32``): the C ``real_t``.
REAL: str
#: Fields of ``abs_core_params_t`` in the order ``Params`` takes them.
PARAM_FIELDS: tuple[str, ...]

class Params:
    """``abs_core_params_t`` filled from :func:`controller.core.backend.param_values`."""

    def __init__(self, values: Sequence[float | int]) -> None: ...
    def values(self) -> tuple[float | int, ...]: ...

class Inputs:
    """``abs_core_inputs_t``: the attributes of :class:`controller.core.types.Inputs` (arrays: views)."""

    wheel_speed_radps: memoryview
    brake_pressure_pa: memoryview
    stack_voltage_v: memoryview
    true_slip_rate_per_s: memoryview
    wheel_speed_valid: memoryview
    pressure_valid: memoryview
    accel_mps2: float
    master_pressure_pa: float
    true_speed_mps: float
    accel_valid: int
    master_valid: int
    pedal_pressed: int
    truth_valid: int

class State:
    """``abs_core_state_t``: the attributes of :class:`controller.core.types.State`."""

    speed_ref_mps: float
    fastest_filt_mps: float
    master_prev_pa: float
    omega_hat_radps: memoryview
    torque_hat_nm: memoryview
    voltage_v: memoryview
    valve_error_pa: memoryview
    pressure_prev_pa: memoryview
    underbrake_ticks: memoryview
    initialised: int
    braking: int
    armed: int
    handed_back: memoryview
    abs_active: memoryview
    modulated_prev: memoryview
    wss_prev_radps: memoryview
    wss_falling: memoryview
    release_hold: memoryview

class Outputs:
    """``abs_core_outputs_t``: the attributes of :class:`controller.core.types.Outputs`."""

    voltage_v: memoryview
    speed_estimate_mps: float
    slip: memoryview
    slip_rate_per_s: memoryview
    sliding_surface: memoryview
    modulate: memoryview
    abs_active: memoryview

def step(params: Params, state: State, inputs: Inputs, outputs: Outputs, /) -> None: ...
def step_batch(params: Params, states: Buffer, inputs: Buffer, outputs: Buffer, /) -> None: ...
def layout() -> dict[str, tuple[int, tuple[tuple[str, int, str, int], ...]]]: ...
def expf(x: float, /) -> float: ...  # _ccore_f32 only
