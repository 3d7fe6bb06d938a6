"""Accuracy figures of the generated FMUs against independent solutions (the
numbers behind tests/test_fmu_accuracy.py, printed instead of asserted).

    python benchmarks/fmu_accuracy.py
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

from tracdyn.analysis.signals import fit_damped_sine
from tracdyn.builder import build_fmu, ensure_fmus
from tracdyn.dsl import fmu
from tracdyn.instance import FmuInstance, simulate

ROOT = Path(__file__).resolve().parents[1]
OUT = Path("/tmp/tracdyn-accuracy")


def accuracy_models():
    """tests/test_fmu_accuracy.py, loaded from its file (tests/ is not a
    package): its test-only components are the models measured here."""
    spec = importlib.util.spec_from_file_location("test_fmu_accuracy",
                                                  ROOT / "tests" / "test_fmu_accuracy.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module                # for inspect: the builder hashes its source
    spec.loader.exec_module(module)
    return module


def main(argv=None):
    argparse.ArgumentParser(description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    models = accuracy_models()
    StiffRotor, ThreeMassChain = models.StiffRotor, models.ThreeMassChain
    ThresholdInertia, linear_chain_solution = models.ThresholdInertia, models.linear_chain_solution
    shaft = ensure_fmus(["TwoMassShaft"], ROOT / "fmus")["TwoMassShaft"]
    J1, C, J2 = 2.1, 3.0e6, 78.0
    f = math.sqrt(C * (J1 + J2) / (J1 * J2)) / (2 * math.pi)
    for solver, extra in (("rodas4", {"solver.rtol": 1e-9, "solver.atol": 1e-11}),
                          ("rk4", {"solver.h_fixed": 2e-5})):
        t, y = simulate(shaft, 0.05, 1e-4, ["shaft.w_rel"], solver=solver,
                        start_values={"inertia1.w": 10.0, **extra})
        fit = fit_damped_sine(t, y["shaft.w_rel"])
        print(f"two-mass frequency, {solver:6s}: {fit.frequency:.6f} Hz vs {f:.6f} Hz, "
              f"relative error {fit.frequency / f - 1:+.2e}")
    d = 60.0
    j_eff = J1 * J2 / (J1 + J2)
    t, y = simulate(shaft, 0.05, 1e-4, ["shaft.w_rel"],
                    start_values={"shaft.d": d, "inertia1.w": 10.0, "solver.rtol": 1e-9,
                                  "solver.atol": 1e-11})
    fit = fit_damped_sine(t, y["shaft.w_rel"])
    print(f"damped decay rate: {fit.decay:.6f} 1/s vs {d / (2 * j_eff):.6f} 1/s, relative error "
          f"{fit.decay / (d / (2 * j_eff)) - 1:+.2e}")
    chain = build_fmu(fmu(ThreeMassChain, rtol=1e-9, atol=1e-12), OUT).path
    names = ["m1.w", "m2.w", "m3.w", "s1.phi_rel", "s2.phi_rel"]
    t, y = simulate(chain, 0.5, 1e-3, names)
    e = (0.5 * 15.0 * y["m1.w"] ** 2 + 0.5 * 1.2 * y["m2.w"] ** 2 + 0.5 * 110.0 * y["m3.w"] ** 2
         + 0.5 * 2.0e7 * y["s1.phi_rel"] ** 2 + 0.5 * 7.0e6 * y["s2.phi_rel"] ** 2)
    print(f"undamped 3-mass chain, 0.5 s, rtol 1e-9: largest energy drift "
          f"{np.max(np.abs(e / e[0] - 1)):.2e}")
    stiff = build_fmu(fmu(StiffRotor, rtol=1e-8, atol=1e-12), OUT).path
    names = ["rotor.phi", "pinion.phi", "load.phi", "rotor.w", "pinion.w", "load.w"]
    t, y = simulate(stiff, 0.1, 1e-3, names)
    exact, _ = linear_chain_solution([15.1, 1.22, 110.0], [2.57e8, 2.0e5],
                                     np.array([0, 0, 0, 0.0, 20.0, 0.0]), t)
    sim = np.column_stack([y[n] for n in names])
    print(f"stiff 2.4 kHz chain, H = 1 ms, RODAS4 rtol 1e-8: largest speed error "
          f"{np.max(np.abs(sim[:, 3:] - exact[:, 3:])) / 20.0:.2e} (of 20 rad/s)")
    ev = build_fmu(fmu(ThresholdInertia, event_tol=1e-12, h_fixed=1e-4), OUT).path
    t_star = math.sqrt(2 * 0.7 / 1.5)
    for solver, code in (("rodas4", 2), ("rk4", 1)):
        inst = FmuInstance(ev)
        try:
            inst.initialize(**{"solver.method": code})
            t, y = inst.run(1.2, 0.01, ["t_hit"])
        finally:
            inst.close()
        print(f"state event, {solver:6s}: located at {y['t_hit'][-1]:.15f} s, analytic "
              f"{t_star:.15f} s, error {y['t_hit'][-1] - t_star:+.1e} s")


if __name__ == "__main__":
    main()
