"""Wall time of one second of simulated time of the switching drive FMU
(AsyncMotorDrive: vector control + PWM inverter + machine) at a 50 us
communication step, driven from Python through FMPy, and through the master
(compiled loop).

    python benchmarks/drive_step.py
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from tracdyn.builder import ensure_fmus
from tracdyn.instance import FmuInstance
from tracdyn.master import Topology

ROOT = Path(__file__).resolve().parents[1]

H = 50e-6


def main(argv=None):
    argparse.ArgumentParser(description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    path = ensure_fmus(["AsyncMotorDrive"], ROOT / "fmus")["AsyncMotorDrive"]
    for mode, label in ((1, "switching"), (2, "averaged")):
        inst = FmuInstance(path)
        try:
            inst.initialize(J=1e6, **{"machine.w": 100.0, "mode": mode})
            inst.set(M_ref=8000.0)
            n = int(round(1.0 / H))
            t0 = time.perf_counter()
            t = 0.0
            for _ in range(n):
                inst.slave.doStep(t, H)
                t += H
            wall = time.perf_counter() - t0
        finally:
            inst.close()
        print(f"{label:9s} FMPy doStep loop:  {wall:6.2f} s per simulated second at H = 50 us")
    topo = Topology(step_size=H, algorithm="gauss_seidel")
    d = topo.add("drive", path, J=1e6, **{"machine.w": 100.0, "mode": 1})
    topo.set_input(d.M_ref, 8000.0)
    topo.set_input("drive.flange.tau", 0.0)
    t0 = time.perf_counter()
    df = topo.simulate(1.0, ["drive.M"], progress=False)
    print(f"switching master (compiled loop): {time.perf_counter() - t0:6.2f} s per simulated "
          f"second, mean torque {df['drive.M'].mean():.0f} N.m")


if __name__ == "__main__":
    main()
