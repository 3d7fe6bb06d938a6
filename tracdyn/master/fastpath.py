"""The compiled back end of the runner (the default path).

Jacobi and Gauss-Seidel at a fixed step run entirely in the compiled loop of
``fastloop.c``, in chunks (so Ctrl-C and the progress bar stay responsive)
(:class:`FastStepper`); the implicit algorithm evaluates its candidate steps
there (:class:`CompiledCandidates`). The Python back end (``fast=False``,
``algorithms``) does the same FMI calls in the same order and is the
reference the tests compare against; both stop and report through
``stepping``.
"""
from __future__ import annotations

import time as _time

import numpy as np

from .algorithms import Candidates
from .errors import TopologyError
from .fastloop import FastLoop, FastLoopUnavailable, SlaveSpec
from .stepping import Limits, TimeGrid, problem_error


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


class FastStepper:
    """Fixed-step Jacobi/Gauss-Seidel in the compiled loop, chunk by chunk
    (the compiled back end of a run; ``algorithms.PythonStepper`` is the other).

    ``t`` and ``n`` (steps done) move on when a chunk has run and its rows
    are recorded; a problem in the chunk raises the exception of
    :func:`stepping.problem_error` with them still at the chunk's start."""

    def __init__(self, run, loop: FastLoop, algorithm: str, grid: TimeGrid, limits: Limits,
                 decimation: int, recorder, bar):
        if limits.bounds:
            raise ValueError("bounds are checked by the Python back end")
        self.run, self.loop = run, loop
        self.algorithm = algorithm
        self.grid = grid
        self.decimation = decimation
        self.max_abs = limits.max_abs or 0.0          # the C loop checks finiteness and max_abs
        self.recorder, self.bar = recorder, bar
        self.t, self.n = grid.start, 0
        self.chunk = 256
        self.buffer = None
        self.pending = None       # an exception of an input function, raised after the steps before it

    def advance(self):
        """Run the next chunk of steps towards the stop time."""
        run, loop, grid = self.run, self.loop, self.grid
        recorder, bar, n, h = self.recorder, self.bar, self.n, grid.h
        if self.pending is not None:
            exc, self.pending = self.pending, None
            raise exc
        remaining = grid.n_full - n
        if remaining <= 0:                            # a last, shorter step
            self._partial_step(grid.time(n))
            return
        steps = min(self.chunk, remaining)
        ext = None
        if loop.callable_slots:
            # the input functions for the whole chunk, ahead of the steps; one that raises
            # (Ctrl-C inside it, a bad value) stops the chunk there: the steps before it run
            # and the exception follows on the next call, at the time it belongs to
            times = grid.start + (n + np.arange(steps)) * h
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
        result = loop.run(grid.start, h, steps, algorithm=self.algorithm, ext_values=ext,
                          decimation=self.decimation, max_abs=self.max_abs, k0=n,
                          out=self.buffer, refresh=False)
        elapsed = _time.perf_counter() - wall
        recorder.add_block(run.reorder(result.records), result.steps_done)
        n += result.steps_done
        t = grid.time(n)
        if bar is not None:
            bar.update(min(bar.total - bar.n, t - grid.start - bar.n))
        if result.problem is not None:
            raise problem_error(result.problem, run.slaves, self.max_abs)
        # aim at ~0.1 s of wall time per chunk
        if elapsed > 0:
            self.chunk = int(min(max(self.chunk * min(4.0, 0.1 / elapsed), 64), 1_000_000))
        if grid.reached(t) and (recorder.last_time is None or recorder.last_time < t - 1e-15):
            recorder.add(t, run.read_row(), force=True)
        self.t, self.n = t, n

    def _partial_step(self, t):
        run, loop = self.run, self.loop
        h = self.grid.stop - t
        ext = None
        if loop.callable_slots:                   # inputs given as functions of time, at t
            ext = np.array([[run.plan.external[s].at(t) for s in loop.callable_slots]])
        result = loop.run(t, h, 1, algorithm=self.algorithm, ext_values=ext,
                          max_abs=self.max_abs, out=np.zeros((2, loop.rec_width)),
                          refresh=False, decimation=1)
        if result.problem is not None:
            raise problem_error(result.problem, run.slaves, self.max_abs)
        self.recorder.add(t + h, run.reorder(result.records)[-1, 1:], force=True)
        self.t, self.n = t + h, self.n + 1


class CompiledCandidates(Candidates):
    """Candidate steps of the implicit algorithm in the compiled loop: the
    FMU states saved and restored in C, one ``eval_step`` call per candidate
    for all FMUs. Re-runs of single FMUs (finite differences) go through
    the Python back end from the same saved states."""

    def __init__(self, run, loop: FastLoop):
        super().__init__(run)
        self.loop = loop

    def save(self):
        problem = self.loop.save_states()
        if problem is not None:
            raise problem_error(problem, self.run.slaves)

    def restore(self, k: int):
        self.run.slaves[k].set_state(self.loop.saved_state(k))

    def free(self):
        """Nothing: the loop keeps its saved states until it is closed."""

    def evaluate(self, t, h, u0, u1, hold=False, ks=None):
        if ks is not None:
            return super().evaluate(t, h, u0, u1, hold, ks)
        # the compiled loop interpolates from u0 to u1 for every FMU that can; holding the
        # inputs at their t+h values is the same call with u0 = u1
        y, problem = self.loop.eval_step(t, h, u1 if hold else u0, u1)
        if problem is not None:
            raise problem_error(problem, self.run.slaves)
        return y
