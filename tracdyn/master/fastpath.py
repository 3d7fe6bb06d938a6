"""The default (compiled) path of the runner.

Jacobi and Gauss-Seidel at a fixed step run entirely in the compiled loop of
``fastloop.c``, in chunks (so Ctrl-C and the progress bar stay responsive);
the implicit algorithm evaluates its candidate steps there. The pure-Python
path (``fast=False``) does the same FMI calls in the same order and is the
reference the tests compare against.
"""
from __future__ import annotations

import ctypes
import time as _time

import numpy as np

from .errors import Diverged, SimulationError, TopologyError
from .fastloop import FastLoop, FastLoopUnavailable, SlaveSpec


def make_loop(run, plan, fast):
    """A FastLoop over the runner's slaves, or None when the compiled path
    does not apply (``fast=True`` turns the reason into an error)."""
    if fast is False:
        return None
    reason = None
    if any(ip.other_links for ip in plan.instances):
        reason = "Integer/Boolean connections are exchanged by the Python path"
    elif run.record_other:
        reason = "Integer/Boolean variables are recorded by the Python path"
    loop = None
    if reason is None:
        specs = []
        for k, (slave, ip) in enumerate(zip(run.slaves, plan.instances)):
            specs.append(SlaveSpec(
                slave.fmu, in_vr=ip.in_vr, in_slot=ip.in_slot, out_vr=ip.out_vr,
                out_slot=ip.out_slot, rec_vr=run.record_vr[k],
                interpolate=slave.info.capabilities["interpolate_inputs"], name=slave.name,
                in_names=ip.in_names, out_names=ip.out_names))
        callables = sorted(s for s, v in plan.external.items() if callable(v.value))
        try:
            loop = FastLoop(specs, plan.n_slots, order=plan.order, ext_slots=callables)
        except FastLoopUnavailable as exc:
            reason = f"the compiled loop is unavailable ({str(exc).splitlines()[0]})"
    if reason:
        if fast is True:
            raise TopologyError(f"the compiled stepping loop cannot run this simulation: {reason}")
        return None
    loop.callable_slots = sorted(s for s, v in plan.external.items() if callable(v.value))
    return loop


def problem_error(problem, run, max_abs=None):
    """The exception of the runner that a FastLoop Problem stands for, with
    the message the pure-Python path gives for the same event."""
    from .algorithms import StepDiscarded
    if problem.kind in ("output", "record"):
        name, v = f"{problem.slave_name}.{problem.variable}", problem.value
        if max_abs and np.isfinite(v):
            return Diverged(f"|{name}| = {abs(v):.6g} exceeds max_abs = {max_abs:g} at "
                            f"t = {problem.time:.9g} s")
        return Diverged(f"{name} = {v!r} at t = {problem.time:.9g} s")
    if problem.kind == "status" and problem.slave is not None:
        slave = run.slaves[problem.slave]
        if problem.status == 2 and problem.function == "fmi2DoStep":
            terminated = slave.terminated()
            last = slave.last_successful_time()
            what = "asked to terminate" if terminated else "discarded the step"
            message = (f"{slave.name} {what} at t = {problem.time:.9g}"
                       + (f" (last successful time {last:.9g})" if last is not None else "")
                       + slave._last_message())
            return StepDiscarded(slave.name, problem.time, terminated, message)
        message = f"{problem.message}{slave._last_message()}"
        return SimulationError(message, instance=slave.name, time=problem.time)
    return SimulationError(problem.message)


class FastStepper:
    """Fixed-step Jacobi/Gauss-Seidel in the compiled loop, chunk by chunk."""

    def __init__(self, run, loop: FastLoop, algorithm: str, decimation: int, max_abs: float):
        self.run, self.loop = run, loop
        self.algorithm = algorithm
        self.decimation = decimation
        self.max_abs = max_abs or 0.0
        self.chunk = 256
        self.buffer = None
        self.pending = None       # an exception of an input function, raised after the steps before it

    def advance(self, t_start, n, h, stop, recorder, bar):
        """Steps from step index n (time t_start + n h) towards ``stop``;
        returns (t, n) after the chunk."""
        run, loop = self.run, self.loop
        if self.pending is not None:
            exc, self.pending = self.pending, None
            raise exc
        remaining = int(np.floor((stop - t_start) / h - n + 1e-9))
        if remaining <= 0:                            # a last, shorter step
            t = t_start + n * h
            return self._partial_step(t, stop - t, recorder, n)
        steps = min(self.chunk, remaining)
        ext = None
        if loop.callable_slots:
            # the input functions for the whole chunk, ahead of the steps; one that raises
            # (Ctrl-C inside it, a bad value) stops the chunk there: the steps before it run
            # and the exception follows on the next call, at the time it belongs to
            times = t_start + (n + np.arange(steps)) * h
            values = []
            try:
                for tk in times:
                    values.append([run.plan.external[s].at(tk) for s in loop.callable_slots])
            except BaseException as exc:              # noqa: B036 (re-raised below or next call)
                if not values:
                    raise
                self.pending = exc
            steps = len(values)
            ext = np.array(values)
        rows = steps // self.decimation + 2
        if self.buffer is None or len(self.buffer) < rows:
            self.buffer = np.zeros((rows, loop.rec_width))
        wall = _time.perf_counter()
        result = loop.run(t_start, h, steps, algorithm=self.algorithm, ext_values=ext,
                          decimation=self.decimation, max_abs=self.max_abs, k0=n,
                          out=self.buffer, refresh=False)
        elapsed = _time.perf_counter() - wall
        recorder.add_block(run.reorder(result.records), result.steps_done)
        n += result.steps_done
        t = t_start + n * h
        if bar is not None:
            bar.update(min(bar.total - bar.n, t - t_start - bar.n))
        if result.problem is not None:
            run.time = t
            raise problem_error(result.problem, run, self.max_abs)
        # aim at ~0.1 s of wall time per chunk
        if elapsed > 0:
            self.chunk = int(min(max(self.chunk * min(4.0, 0.1 / elapsed), 64), 1_000_000))
        if n * h >= stop - t_start - 1e-12 * max(1.0, abs(stop)) and \
                (recorder.last_time is None or recorder.last_time < t - 1e-15):
            recorder.add(t, run.read_row(), force=True)
        return t, n

    def _partial_step(self, t, h, recorder, n):
        run, loop = self.run, self.loop
        ext = None
        if loop.callable_slots:                   # inputs given as functions of time, at t
            ext = np.array([[run.plan.external[s].at(t) for s in loop.callable_slots]])
        result = loop.run(t, h, 1, algorithm=self.algorithm, ext_values=ext,
                          max_abs=self.max_abs, out=np.zeros((2, loop.rec_width)),
                          refresh=False, decimation=1)
        if result.problem is not None:
            raise problem_error(result.problem, run, self.max_abs)
        recorder.add(t + h, run.reorder(result.records)[-1, 1:], force=True)
        return t + h, n + 1


def state_handle(loop: FastLoop, k: int):
    """The FMU state saved by ``loop.save_states()`` for slave k, as FMPy
    expects it (for single-slave rollbacks from Python)."""
    return ctypes.c_void_p(loop._states[k])
