"""One FMU driven by hand, outside any topology: for tests, benchmarks and
quick looks at a single FMU.

``FmuInstance`` is the master's :class:`~tracdyn.master.slave.Slave` with the
FMI status left as FMPy raises it: every call that returns fmi2Error or
fmi2Fatal raises ``FMICallException`` (re-exported here), so a caller sees
which call the FMU refused, and the FMU's own messages are kept in
``messages``. Values are set and read by variable name; ``run`` steps with a
fixed communication step and records outputs. ``simulate`` and ``refusal``
are the two one-call uses of it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .master.slave import ERROR, FMICallException, Slave, read_fmu

__all__ = ["FMICallException", "FmuInstance", "refusal", "simulate"]

SOLVER_METHODS = {"rk4": 1, "rodas4": 2}     # values of the runtime's solver.method


class FmuInstance(Slave):
    """One instance of an FMU (a .fmu file or an unzipped folder) with a
    logger that keeps every message.

    ``unzipdir``: an already extracted copy of ``fmu_path`` to load from (to
    instantiate the same FMU many times without unzipping it each time).
    """

    def __init__(self, fmu_path, name: str = "instance", unzipdir=None, logging_on: bool = False):
        self.fmu_path = Path(fmu_path)
        super().__init__(name, read_fmu(unzipdir or fmu_path), logging_on)
        self.time = 0.0

    def call(self, what: str, fn, *args):
        """Call an FMPy method as it is: fmi2Error/fmi2Fatal raise FMICallException."""
        return fn(*args)

    @property
    def slave(self):
        """The FMPy ``FMU2Slave``, for FMI calls by their own (camelCase) names."""
        return self.fmu

    @property
    def md(self):
        """FMPy's model description."""
        return self.info.md

    @property
    def vars(self) -> dict:
        """Model variables by name."""
        return self.info.variables

    # ---------------------------------------------------------------- values
    def set(self, **values):
        """Set variables by name (any type)."""
        self.set_values(values)

    def get(self, *names):
        """Values of the named variables: one value for one name, else a list."""
        out = self.get_values(names)
        return out[0] if len(out) == 1 else out

    # ---------------------------------------------------------------- running
    def initialize(self, start: float = 0.0, tolerance: float | None = None, **values):
        """fmi2SetupExperiment at ``start`` [s], set ``values`` by name, then
        enter and exit initialisation mode."""
        self.setup(start, None, tolerance)
        self.set_values(values)
        self.enter_initialization()
        self.exit_initialization()
        self.time = start

    def run(self, stop: float, step: float, outputs, inputs=None):
        """Step to ``stop`` [s] with communication step ``step`` [s]; returns
        ``(t, {name: array})`` with the outputs at every communication point,
        the start included. ``inputs`` maps input names to functions of t [s],
        set before each step."""
        n = int(round((stop - self.time) / step))
        ts = [self.time]
        rows = [self.get_values(outputs)]
        for _ in range(n):
            if inputs:
                self.set_values({name: fn(self.time) for name, fn in inputs.items()})
            self.fmu.doStep(self.time, step)
            self.time += step
            ts.append(self.time)
            rows.append(self.get_values(outputs))
        data = np.array(rows)
        return np.array(ts), {o: data[:, i] for i, o in enumerate(outputs)}

    def errors(self) -> list[str]:
        """Text of every message logged with status fmi2Error or worse."""
        return [m for s, c, m in self.messages if s >= ERROR]


def refusal(fmu_path, name: str, value, unzipdir=None) -> tuple[str | None, str]:
    """Where an FMU refuses ``name = value`` before running: "set" (fmi2Set*
    outside min/max), "enter" or "exit" (the checks of initialisation), or
    None when it accepts it; and the text of the errors it logged."""
    inst = FmuInstance(fmu_path, unzipdir=unzipdir)
    try:
        inst.setup(0.0, None, None)
        where = "set"
        try:
            inst.set(**{name: value})
            where = "enter"
            inst.enter_initialization()
            where = "exit"
            inst.exit_initialization()
            where = None
        except FMICallException:
            pass
        return where, " ".join(inst.errors())
    finally:
        inst.close()


def simulate(fmu_path, stop: float, step: float, outputs, start_values=None, solver=None,
             tolerance=None, inputs=None):
    """Initialise one instance with ``start_values`` (and ``solver``: "rk4" or
    "rodas4", the runtime's solver.method) and run it to ``stop`` [s] with
    communication step ``step`` [s]; returns ``(t, {output: array})`` as
    :meth:`FmuInstance.run`."""
    inst = FmuInstance(fmu_path)
    try:
        values = dict(start_values or {})
        if solver is not None:
            values["solver.method"] = SOLVER_METHODS[solver]
        inst.initialize(tolerance=tolerance, **values)
        return inst.run(stop, step, outputs, inputs)
    finally:
        inst.close()
