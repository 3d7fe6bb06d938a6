"""Wall time of one communication step of one FMU called from Python (FMPy's
FMU2Slave), per FMU and solver.

    python benchmarks/fmu_step.py [--steps 20000]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from tracdyn.builder import ensure_fmus
from tracdyn.instance import FmuInstance

ROOT = Path(__file__).resolve().parents[1]

CASES = [
    # FMU, solver, start values, communication step
    ("Inertia", "rodas4", {"flange_a.tau": 10.0}, 1e-4),
    ("Inertia", "rk4", {"flange_a.tau": 10.0}, 1e-4),
    ("SpringDamper", "rodas4", {"flange_b.phi": 1e-3}, 1e-4),
    ("TwoMassShaft", "rodas4", {"inertia1.w": 10.0}, 1e-4),
    ("TwoMassShaft", "rk4", {"inertia1.w": 10.0, "solver.h_fixed": 2e-5}, 1e-4),
]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args(argv)
    paths = ensure_fmus(sorted({case[0] for case in CASES}), ROOT / "fmus")
    print(f"{'FMU':14s} {'solver':7s} {'H [s]':>8s} {'us/step':>9s}")
    for name, solver, start, h in CASES:
        inst = FmuInstance(paths[name])
        try:
            inst.initialize(**{"solver.method": {"rk4": 1, "rodas4": 2}[solver], **start})
            do_step = inst.slave.doStep
            t = 0.0
            t0 = time.perf_counter()
            for _ in range(args.steps):
                do_step(t, h)
                t += h
            us = (time.perf_counter() - t0) / args.steps * 1e6
        finally:
            inst.close()
        print(f"{name:14s} {solver:7s} {h:8.0e} {us:9.2f}")


if __name__ == "__main__":
    main()
