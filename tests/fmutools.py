"""Small helpers for driving FMUs from tests through FMPy's FMU2Slave."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi1 import calloc, free

__all__ = ["Instance", "FMICallException", "simulate"]


class Instance:
    """One instance of an FMU with a logger that keeps every message."""

    def __init__(self, fmu_path, name="instance", unzipdir=None, logging_on=False):
        self.fmu_path = Path(fmu_path)
        self._own_dir = unzipdir is None
        self.unzipdir = Path(unzipdir or extract(str(fmu_path), tempfile.mkdtemp(prefix="fmu-")))
        self.md = read_model_description(str(self.unzipdir))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []

        def logger(env, instance_name, status, category, message):
            self.messages.append((status, category.decode(),
                                  message.decode().replace("%%", "%")))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # No fmpy.logging.addLoggerProxy here: the proxy keeps one global
        # Python logger, which dangles once an instance is freed. The runtime
        # passes fully formatted messages (with '%' doubled for printf-style
        # loggers), so a plain callback sees the text.
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self.unzipdir),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)

    # ---------------------------------------------------------------- values
    def vr(self, name):
        return self.vars[name].valueReference

    def set(self, **values):
        for name, value in values.items():
            self.set_value(name, value)

    def set_value(self, name, value):
        var = self.vars[name]
        if var.type == "Real":
            self.slave.setReal([var.valueReference], [float(value)])
        elif var.type in ("Integer", "Enumeration"):
            self.slave.setInteger([var.valueReference], [int(value)])
        else:
            self.slave.setBoolean([var.valueReference], [bool(value)])

    def get(self, *names):
        out = []
        for name in names:
            var = self.vars[name]
            if var.type == "Real":
                out.append(self.slave.getReal([var.valueReference])[0])
            elif var.type in ("Integer", "Enumeration"):
                out.append(self.slave.getInteger([var.valueReference])[0])
            else:
                out.append(self.slave.getBoolean([var.valueReference])[0])
        return out[0] if len(out) == 1 else out

    def initialize(self, start=0.0, tolerance=None, **values):
        self.slave.setupExperiment(tolerance=tolerance, startTime=start)
        self.set(**values)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.time = start

    def run(self, stop, step, outputs, inputs=None):
        """Step to ``stop`` with communication step ``step``; returns
        (t, {name: array}). ``inputs`` maps input names to functions of t."""
        n = int(round((stop - self.time) / step))
        ts = [self.time]
        rows = [[self.get(o) for o in outputs]]
        for _ in range(n):
            if inputs:
                for name, fn in inputs.items():
                    self.set_value(name, fn(self.time))
            self.slave.doStep(self.time, step)
            self.time += step
            ts.append(self.time)
            rows.append([self.get(o) for o in outputs])
        data = np.array(rows)
        return np.array(ts), {o: data[:, i] for i, o in enumerate(outputs)}

    def errors(self):
        return [m for s, c, m in self.messages if s >= 3]

    def close(self):
        try:
            self.slave.terminate()
        except FMICallException:
            pass
        self.slave.freeInstance()
        if self._own_dir:
            shutil.rmtree(self.unzipdir, ignore_errors=True)



def refusal(fmu_path, name, value, unzipdir=None):
    """Where an FMU refuses ``name = value`` before running: "set" (fmi2Set*
    outside min/max), "enter" or "exit" (the checks of initialisation), or
    None when it accepts it; and the text of the errors it logged."""
    inst = Instance(fmu_path, unzipdir=unzipdir)
    try:
        inst.slave.setupExperiment(startTime=0.0)
        where = "set"
        try:
            inst.set(**{name: value})
            where = "enter"
            inst.slave.enterInitializationMode()
            where = "exit"
            inst.slave.exitInitializationMode()
            where = None
        except FMICallException:
            pass
        return where, " ".join(inst.errors())
    finally:
        inst.close()

def simulate(fmu_path, stop, step, outputs, start_values=None, solver=None, tolerance=None,
             inputs=None):
    inst = Instance(fmu_path)
    try:
        values = dict(start_values or {})
        if solver is not None:
            values["solver.method"] = {"rk4": 1, "rodas4": 2}[solver]
        inst.initialize(tolerance=tolerance, **values)
        return inst.run(stop, step, outputs, inputs)
    finally:
        inst.close()
