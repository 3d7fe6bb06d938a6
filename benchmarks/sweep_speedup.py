"""Speed-up of a CPU-bound parameter sweep on 1 and 2 dask workers
(tracdyn.analysis.sweep): 40 co-simulations of a two-mass shaft from three
FMUs (Inertia - SpringDamper - Inertia, implicit algorithm, h = 20 us, 50 ms,
a few hundred ms of wall time each) over a grid of shaft stiffness and wheel
inertia, each reduced to its fitted natural frequency.

    python benchmarks/sweep_speedup.py [--points 40] [--stop 0.05] [--step 2e-5]

Prints the serial time (in this process, no dask), then per worker count the
time to start the LocalCluster, the sweep itself (FMU bytes scattered, tasks,
results gathered) and the shutdown, and the speed-up of 2 workers over 1 on
the sweep alone and on the total. The frequencies are checked against the
analytic value and the three runs against each other.
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from tracdyn.analysis.sweep import Simulation, fitted_frequency, grid, sweep
from tracdyn.analysis.torsion import Coupling, TorsionChain
from tracdyn.builder import ensure_fmus

ROOT = Path(__file__).resolve().parents[1]

J1 = 2.1


class ThreeFmuShaft:
    """build(fmu_paths, point): the shaft as three FMUs, motor spinning at 10 rad/s."""

    def __init__(self, step):
        self.step = step

    def __call__(self, fmu_paths, point):
        chain = TorsionChain([J1, point["J"]], [Coupling(point["c"], name="shaft")],
                             ["motor", "wheel"])
        return chain.topology(fmu_paths, step_size=self.step, w0=[10.0, 0.0])


class TimedSimulation(Simulation):
    """The simulation with its own wall and CPU time (of the worker process)."""

    def __call__(self, point, fmu_paths):
        w0, c0 = time.perf_counter(), time.process_time()
        row = super().__call__(point, fmu_paths)
        return {**row, "sim_wall_s": time.perf_counter() - w0,
                "sim_cpu_s": time.process_time() - c0}


def fmus():
    return ensure_fmus(["Inertia", "SpringDamper"], ROOT / "fmus")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=40)
    ap.add_argument("--stop", type=float, default=0.05)
    ap.add_argument("--step", type=float, default=2e-5)
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    n_c = max(1, math.ceil(args.points / 5))
    points = grid(c=np.linspace(1e6, 4e6, n_c), J=np.linspace(20.0, 100.0, 5)).iloc[:args.points]
    files = fmus()
    sim = TimedSimulation(ThreeFmuShaft(args.step), stop_time=args.stop, outputs=["shaft.tau"],
                          reduce=fitted_frequency("shaft.tau"))
    timing = ["sim_wall_s", "sim_cpu_s"]
    print(f"{len(points)} co-simulations of a 3-FMU shaft, h = {args.step:g} s, "
          f"{args.stop:g} s each; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} "
          f"before the run")

    t0 = time.perf_counter()
    serial = sweep(sim, points, fmus=files, serial=True, progress=False)
    t_serial = time.perf_counter() - t0
    print(f"  serial (this process)   sweep {t_serial:6.2f} s   "
          f"({t_serial / len(points) * 1e3:.0f} ms per simulation; {_cpu(serial, t_serial)})")

    times = {}
    for n in (1, 2):
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
        client = Client(cluster)
        t1 = time.perf_counter()
        df = sweep(sim, points, fmus=files, client=client, progress=False)
        t2 = time.perf_counter()
        client.close()
        cluster.close()
        t3 = time.perf_counter()
        times[n] = (t1 - t0, t2 - t1, t3 - t2, t3 - t0)
        assert df["error"].isna().all(), df["error"].dropna().unique()
        pd.testing.assert_frame_equal(df.drop(columns=timing), serial.drop(columns=timing))
        print(f"  {n} worker{'s' if n > 1 else ' '}               sweep {t2 - t1:6.2f} s   "
              f"(cluster start {t1 - t0:.2f} s, shutdown {t3 - t2:.2f} s, total {t3 - t0:.2f} s; "
              f"chunk size {df.attrs['chunk_size']}; {_cpu(df, t2 - t1)})")
    print(f"  speed-up 2 workers / 1 worker: sweep {times[1][1] / times[2][1]:.2f}x, "
          f"total {times[1][3] / times[2][3]:.2f}x; 2 workers vs serial {t_serial / times[2][1]:.2f}x")
    f_exact = np.sqrt(points["c"] * (J1 + points["J"]) / (J1 * points["J"])) / (2 * math.pi)
    err = np.max(np.abs(serial["frequency"].to_numpy() / f_exact.to_numpy() - 1))
    print(f"  largest relative error of the fitted frequency against the analytic: {err:.1e}")
    print(f"  load average after the run {os.getloadavg()[0]:.2f} (other processes on the "
          f"machine share the CPUs and lower the speed-up)")


def _cpu(df, wall):
    """CPU seconds the simulations got, and that over the sweep's wall time
    (the parallelism achieved; 2 is the most on 2 free CPUs)."""
    cpu = df["sim_cpu_s"].sum()
    return (f"simulations {df['sim_wall_s'].sum():.1f} s wall, {cpu:.1f} s CPU, "
            f"CPU/wall {cpu / wall:.2f}")


if __name__ == "__main__":
    main()
