"""The induction machine at fixed voltage and frequency against the
equivalent circuit: torque versus slip, no-load current, breakdown torque."""
import cmath
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from components.electrical.induction_machine import InductionMachine
from components.electrical.three_phase_source import ThreePhaseSource
from tracdyn.dsl import Component, connect, fmu
from tracdyn.instance import FmuInstance

R1, R2, L1S, L2S, LH, P = 0.037, 0.029, 0.55e-3, 0.55e-3, 23e-3, 2
U, F = 1780.0, 50.0
W1 = 2 * math.pi * F


class SuppliedMachine(Component):
    """The machine on a stiff 50 Hz supply; a huge rotor inertia holds the speed."""

    supply = ThreePhaseSource(U=U, f=F)
    machine = InductionMachine(J=1e9)

    def equations(self):
        return [connect(self.supply.u_a, self.machine.u_a),
                connect(self.supply.u_b, self.machine.u_b),
                connect(self.supply.u_c, self.machine.u_c)]


def steady_state(s):
    """Peak space-vector phasors of the T equivalent circuit at slip s."""
    L1, L2 = LH + L1S, LH + L2S
    A = np.array([[R1 + 1j * W1 * L1, 1j * W1 * LH],
                  [1j * s * W1 * LH, R2 + 1j * s * W1 * L2]])
    i1, i2 = np.linalg.solve(A, [U, 0.0])
    psi1, psi2 = L1 * i1 + LH * i2, LH * i1 + L2 * i2
    return i1, i2, psi1, psi2


def circuit_torque(s):
    """Air-gap power over synchronous speed: 3/2 p |i2|^2 R2 / (s w1) (peak values)."""
    if s == 0:
        return 0.0
    _, i2, _, _ = steady_state(s)
    return 1.5 * P * abs(i2) ** 2 * R2 / (s * W1)


@pytest.fixture(scope="module")
def machine_fmu(build_test_fmu):
    return build_test_fmu(fmu(SuppliedMachine, rtol=1e-10, atol=1e-9))


def run_at_slip(path, s, stop=0.06):
    i1, i2, psi1, psi2 = steady_state(s)
    w = (1 - s) * W1 / P
    inst = FmuInstance(path)
    try:
        inst.initialize(**{"machine.psi1a": psi1.real, "machine.psi1b": psi1.imag,
                           "machine.psi2a": psi2.real, "machine.psi2b": psi2.imag,
                           "machine.w": w})
        t, y = inst.run(stop, 2e-5, ["machine.M", "machine.i_a", "machine.i_b", "machine.w",
                                     "machine.f1", "machine.i_1d", "machine.i_1q"])
    finally:
        inst.close()
    return t, y, i1, psi2


@pytest.mark.parametrize("s", [0.005, 0.011, 0.03, -0.01])
def test_torque_versus_slip_follows_the_equivalent_circuit(machine_fmu, s):
    t, y, i1, psi2 = run_at_slip(machine_fmu, s)
    T = circuit_torque(s)
    assert np.mean(y["machine.M"]) == pytest.approx(T, rel=0.01)
    assert np.ptp(y["machine.M"]) < 1e-3 * abs(T)                    # a steady state
    assert np.max(np.abs(y["machine.i_a"])) == pytest.approx(abs(i1), rel=0.01)
    assert np.mean(y["machine.f1"]) == pytest.approx(F, rel=1e-4)
    # field-oriented currents: i1 split along and across psi2
    along = (i1 * psi2.conjugate()).real / abs(psi2)
    across = (i1 * psi2.conjugate()).imag / abs(psi2)
    assert np.mean(y["machine.i_1d"]) == pytest.approx(along, rel=0.01)
    assert np.mean(y["machine.i_1q"]) == pytest.approx(across, rel=0.01)


def test_no_load_current(machine_fmu):
    t, y, i1, _ = run_at_slip(machine_fmu, 0.0)
    expected = U / abs(R1 + 1j * W1 * (LH + L1S))
    assert abs(i1) == pytest.approx(expected, rel=1e-12)
    assert np.max(np.abs(y["machine.i_a"])) == pytest.approx(expected, rel=0.01)
    assert abs(np.mean(y["machine.M"])) < 1e-3 * circuit_torque(0.011)


def test_breakdown_torque(machine_fmu):
    best = minimize_scalar(lambda s: -circuit_torque(s), bounds=(1e-3, 0.5), method="bounded",
                           options={"xatol": 1e-9})
    s_k, T_k = best.x, -best.fun
    # the textbook approximation s_k = R2 / sqrt(R1^2 + X^2) (X = w1 (L1s + L2s)) as a check
    assert s_k == pytest.approx(R2 / math.hypot(R1, W1 * (L1S + L2S * (1 + L1S / LH))), rel=0.1)
    t, y, _, _ = run_at_slip(machine_fmu, s_k)
    assert np.mean(y["machine.M"]) == pytest.approx(T_k, rel=0.01)
    # a little off the optimum on both sides the torque is lower
    for ds in (-0.3, 0.3):
        t2, y2, _, _ = run_at_slip(machine_fmu, s_k * (1 + ds))
        assert np.mean(y2["machine.M"]) < np.mean(y["machine.M"])


def test_machine_data_are_declared_once_for_machine_controller_and_drive():
    """InductionMachine, VectorControl and AsyncMotorDrive take the machine data
    from one record: the same defaults, units, bounds and types, and the
    defaults are the equivalent circuit this file checks against."""
    from components.electrical.async_motor_drive import AsyncMotorDrive
    from components.electrical.machine_data import INDUCTION_MACHINE_DATA, machine_parameters
    from components.electrical.vector_control import VectorControl
    from tracdyn.dsl.declarations import declarations_of

    circuit = dict(R1=R1, R2=R2, L1s=L1S, L2s=L2S, Lh=LH, p=P)
    for cls, names in [(InductionMachine, "R1 R2 L1s L2s Lh p J"),
                       (VectorControl, "R1 R2 L1s L2s Lh p psi_rN w_base I_max"),
                       (AsyncMotorDrive, "R1 R2 L1s L2s Lh p J psi_rN w_base I_max")]:
        declared = declarations_of(cls)
        for name in names.split():
            default, record = INDUCTION_MACHINE_DATA[name]
            decl = declared[name]
            expected_min = record.get("min", 0 if record.get("positive") else None)
            assert (decl.default, decl.unit, decl.type, decl.min, decl.max) == (
                default, record.get("unit", ""), record.get("type", float), expected_min,
                record.get("max")), (cls.__name__, name)
            assert decl.default == circuit.get(name, decl.default), (cls.__name__, name)
    with pytest.raises(KeyError, match="J"):
        machine_parameters("R1 R2", J="Rotor inertia (model)")
