"""The compiled stepping loop (tracdyn.master.fastloop) against the same
loops written in plain Python with FMPy calls: bit-identical results for
Jacobi, Gauss-Seidel and candidate steps (eval_step), problem reports
(non-finite and out-of-bound values, FMU status), decimation, chunking and
buffer-full behaviour, and the build cache."""
from __future__ import annotations

import ctypes
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from tracdyn.instance import FmuInstance
from tracdyn.master import fastlib, fastloop
from tracdyn.master.fastloop import FastLoop, FastLoopUnavailable, SlaveSpec

H = 1e-3
RK4 = {"solver.method": 1, "solver.h_fixed": H}

# value references of the shipped FMUs (checked against the model descriptions
# in test_value_references)
INERTIA = {"in": ["flange_a.tau", "flange_b.tau"],
           "out": ["flange_a.phi", "flange_a.w", "flange_b.phi", "flange_b.w"],
           "rec": ["phi", "w", "a"]}
SPRING = {"in": ["flange_a.phi", "flange_a.w", "flange_b.phi", "flange_b.w"],
          "out": ["flange_a.tau", "flange_b.tau"],
          "rec": ["tau", "phi_rel"]}


class Chain:
    """inertia - spring - inertia - ... (alternating, starting with an
    inertia); free end flanges are external input slots."""

    def __init__(self, fmus, kinds, params, solver=RK4, interpolate=True, prefix="c", start=0.0):
        self.insts = []
        self.specs = []
        self.kinds = kinds
        n_out = 0
        out_slots = []
        for kind in kinds:
            k = len((INERTIA if kind == "I" else SPRING)["out"])
            out_slots.append(list(range(n_out, n_out + k)))
            n_out += k
        ext = []
        next_slot = n_out

        def new_ext():
            nonlocal next_slot
            ext.append(next_slot)
            next_slot += 1
            return next_slot - 1

        for i, kind in enumerate(kinds):
            desc = INERTIA if kind == "I" else SPRING
            path = fmus["Inertia" if kind == "I" else "SpringDamper"]
            inst = FmuInstance(path, f"{prefix}{i}{kind}")
            inst.initialize(start=start, **solver, **params[i])
            self.insts.append(inst)
            if kind == "I":
                # flange_a.tau from the left spring's flange_b.tau, flange_b.tau
                # from the right spring's flange_a.tau
                a = out_slots[i - 1][1] if i > 0 else new_ext()
                b = out_slots[i + 1][0] if i + 1 < len(kinds) else new_ext()
                in_slot = [a, b]
            else:
                left = out_slots[i - 1]                   # inertia: a.phi a.w b.phi b.w
                if i + 1 < len(kinds):
                    right = out_slots[i + 1][:2]
                else:
                    right = [new_ext(), new_ext()]
                in_slot = [left[2], left[3], right[0], right[1]]
            self.specs.append(SlaveSpec(
                fmu=inst.slave,
                in_vr=[inst.vr(n) for n in desc["in"]], in_slot=in_slot,
                out_vr=[inst.vr(n) for n in desc["out"]], out_slot=out_slots[i],
                rec_vr=[inst.vr(n) for n in desc["rec"]],
                interpolate=interpolate, name=inst.slave.instanceName,
                in_names=desc["in"], out_names=desc["out"], rec_names=desc["rec"]))
        self.n_signals = next_slot
        self.ext_slots = ext

    def loop(self, **kw):
        return FastLoop(self.specs, self.n_signals, ext_slots=self.ext_slots, **kw)

    def close(self):
        for inst in self.insts:
            inst.close()


@pytest.fixture
def chains(shipped_fmus):
    made = []

    def make(kinds, params, **kw):
        c = Chain(shipped_fmus, kinds, params, prefix=f"c{len(made)}_", **kw)
        made.append(c)
        return c

    yield make
    for c in made:
        c.close()


def three(c=1e3, d=1.0):
    return ["I", "S", "I"], [{"J": 1.0}, {"c": c, "d": d}, {"J": 2.0}]


def seven():
    kinds = ["I", "S", "I", "S", "I", "S", "I"]
    params = [{"J": 1.0 + 0.1 * i} if k == "I" else {"c": 2e3 * (1 + i), "d": 0.5}
              for i, k in enumerate(kinds)]
    return kinds, params


# ------------------------------------------------------------------ reference

def py_run(chain, signals, t0, h, n_steps, algorithm, order=None, ext_values=None,
           decimation=1, k0=0, record_initial=False):
    """The loops of tdm_run, in plain Python with FMPy FMU2Slave calls."""
    specs = chain.specs
    order = range(len(specs)) if order is None else order
    ext = chain.ext_slots

    def get_outputs(s):
        y = s.fmu.getReal(list(s.out_vr))
        for slot, v in zip(s.out_slot, y):
            signals[slot] = v

    def set_inputs(s):
        s.fmu.setReal(list(s.in_vr), [float(signals[j]) for j in s.in_slot])

    def row(t):
        r = [t]
        for s in specs:
            r += s.fmu.getReal(list(s.rec_vr))
        return r

    for s in specs:
        get_outputs(s)
    rows = [row(t0 + k0 * h)] if record_initial else []
    for m in range(n_steps):
        k = k0 + m
        t = t0 + k * h
        if ext_values is not None:
            for j, slot in enumerate(ext):
                signals[slot] = ext_values[m][j]
        if algorithm == "gauss_seidel":
            for i in order:
                set_inputs(specs[i])
                specs[i].fmu.doStep(t, h, False)
                get_outputs(specs[i])
        else:
            for s in specs:
                set_inputs(s)
            for s in specs:
                s.fmu.doStep(t, h, False)
            for s in specs:
                get_outputs(s)
        if (k + 1) % decimation == 0:
            rows.append(row(t0 + (k + 1) * h))
    return np.array(rows).reshape(-1, 1 + sum(len(s.rec_vr) for s in specs))


def test_value_references(shipped_fmus):
    for name, desc in (("Inertia", INERTIA), ("SpringDamper", SPRING)):
        inst = FmuInstance(shipped_fmus[name])
        try:
            for n in desc["in"]:
                assert inst.vars[n].causality == "input"
            for n in desc["out"]:
                assert inst.vars[n].causality == "output"
            assert inst.md.coSimulation.canInterpolateInputs
        finally:
            inst.close()


# ------------------------------------------------------------------ run

@pytest.mark.parametrize("algorithm", ["gauss_seidel", "jacobi"])
@pytest.mark.parametrize("shape", ["three", "seven"])
def test_run_bit_identical_to_python(chains, algorithm, shape):
    kinds, params = three() if shape == "three" else seven()
    fast, ref = chains(kinds, params), chains(kinds, params)
    n = 300
    rng = np.random.default_rng(1)
    ext = rng.normal(0.0, 20.0, size=(n, len(fast.ext_slots)))
    loop = fast.loop()
    res = loop.run(0.0, H, n, algorithm, ext_values=ext, record_initial=True)
    assert res.problem is None and res.steps_done == n
    signals = np.zeros(ref.n_signals)
    expect = py_run(ref, signals, 0.0, H, n, algorithm, ext_values=ext, record_initial=True)
    assert res.records.shape == expect.shape == (n + 1, loop.rec_width)
    assert np.array_equal(res.records, expect)
    assert np.array_equal(loop.signals, signals)
    assert np.abs(res.records[-1, 1:]).max() > 1e-3       # something moved
    assert loop.rec_columns[:4] == ["time", f"{fast.specs[0].name}.phi",
                                    f"{fast.specs[0].name}.w", f"{fast.specs[0].name}.a"]
    loop.close()


def test_jacobi_differs_from_gauss_seidel(chains):
    a, b = chains(*three()), chains(*three())
    ra = a.loop().run(0.0, H, 50, "jacobi", ext_values=np.full((50, 2), 5.0))
    rb = b.loop().run(0.0, H, 50, "gauss_seidel", ext_values=np.full((50, 2), 5.0))
    assert not np.array_equal(ra.records, rb.records)


def test_gauss_seidel_order(chains):
    kinds, params = seven()
    fast, ref = chains(kinds, params), chains(kinds, params)
    order = [6, 4, 5, 2, 3, 0, 1]
    loop = fast.loop(order=[0, 1, 2, 3, 4, 5, 6])
    loop.signals[fast.ext_slots] = [3.0, -1.0]
    res = loop.run(0.0, H, 100, "gauss_seidel", order=order, decimation=10)
    signals = np.zeros(ref.n_signals)
    signals[ref.ext_slots] = [3.0, -1.0]
    expect = py_run(ref, signals, 0.0, H, 100, "gauss_seidel", order=order, decimation=10)
    assert np.array_equal(res.records, expect)
    with pytest.raises(ValueError, match="permutation"):
        loop.run(0.0, H, 1, "gauss_seidel", order=[0, 0, 1, 2, 3, 4, 5])


def test_rodas4_and_chunked_runs_with_decimation(chains):
    kinds, params = three(c=5e4, d=3.0)
    rodas = {"solver.method": 2}
    t0, n, dec = 0.25, 50, 7
    fast = chains(kinds, params, solver=rodas, start=t0)
    ref = chains(kinds, params, solver=rodas, start=t0)
    ext = np.linspace(0, 100, 2 * n).reshape(n, 2)
    signals = np.zeros(ref.n_signals)
    expect = py_run(ref, signals, t0, H, n, "gauss_seidel", ext_values=ext, decimation=dec)
    assert expect.shape[0] == n // dec
    loop = fast.loop()
    parts = []
    k = 0
    for chunk in (20, 1, 13, 16):
        r = loop.run(t0, H, chunk, "gauss_seidel", ext_values=ext[k:k + chunk],
                     decimation=dec, k0=k, refresh=(k == 0))
        assert r.problem is None and r.steps_done == chunk
        parts.append(r.records)
        k += chunk
    got = np.concatenate(parts)
    assert np.array_equal(got, expect)
    assert np.array_equal(got[:, 0], t0 + np.arange(dec, n + 1, dec) * H)


def test_buffer_full_keeps_rows_and_resumes(chains):
    fast, ref = chains(*three()), chains(*three())
    n, dec = 20, 2
    signals = np.zeros(ref.n_signals)
    signals[ref.ext_slots] = [10.0, 0.0]
    expect = py_run(ref, signals, 0.0, H, n, "gauss_seidel", decimation=dec)
    loop = fast.loop()
    loop.signals[fast.ext_slots] = [10.0, 0.0]
    buf = np.full((3, loop.rec_width), -1.0)
    r = loop.run(0.0, H, n, "gauss_seidel", decimation=dec, out=buf)
    # rows after steps 2, 4, 6; step 8 would need a fourth: the loop stops before it
    assert r.steps_done == 7
    assert r.problem.kind == "buffer_full" and r.problem.step == 7
    assert r.problem.capacity == 3
    assert r.problem.message.startswith("stopped at t = 0.007 : record buffer full")
    assert np.shares_memory(r.records, buf)
    assert np.array_equal(r.records, expect[:3])
    # resume into a second buffer, appending after one unused row
    buf2 = np.zeros((10, loop.rec_width))
    r2 = loop.run(0.0, H, n - 7, "gauss_seidel", decimation=dec, k0=7, out=buf2, out_row=1,
                  refresh=False)
    assert r2.problem is None and r2.steps_done == 13
    assert np.array_equal(r2.records, expect[3:])
    assert np.array_equal(buf2[1:1 + len(r2.records)], expect[3:])
    # an initial row with no room at all
    r3 = loop.run(0.0, H, 5, "gauss_seidel", k0=20, out=np.zeros((0, loop.rec_width)),
                  record_initial=True)
    assert r3.steps_done == 0 and r3.problem.kind == "buffer_full"


def test_nonfinite_output_stops_and_keeps_rows(chains):
    # a spring so stiff that its torque overflows to inf within a few steps
    kinds, params = three(c=1e300, d=0.0)
    fast = chains(kinds, params)
    ref = chains(kinds, params)
    loop = fast.loop()
    loop.signals[fast.ext_slots] = [10.0, 0.0]
    r = loop.run(0.0, H, 100, "gauss_seidel")
    p = r.problem
    assert p is not None and p.kind == "output"
    assert p.slave == 1 and p.slave_name == fast.specs[1].name
    assert p.variable in ("flange_a.tau", "flange_b.tau") and math.isinf(p.value)
    assert 0 < r.steps_done < 100
    assert p.step == r.steps_done
    assert p.time == pytest.approx((r.steps_done + 1) * H, abs=0)
    assert p.message == (f"stopped at t = {p.time:.10g} : {fast.specs[1].name}."
                         f"{p.variable} = inf")
    assert len(r.records) == r.steps_done
    assert np.isfinite(r.records).all()
    # the same rows as plain Python up to the problem
    signals = np.zeros(ref.n_signals)
    signals[ref.ext_slots] = [10.0, 0.0]
    expect = py_run(ref, signals, 0.0, H, r.steps_done, "gauss_seidel")
    assert np.array_equal(r.records, expect)
    # the offending value is in the signals
    slot = fast.specs[1].out_slot[p.entry]
    assert loop.signals[slot] == p.value


def test_max_abs_bound(chains):
    # unstable explicit coupling of a stiff spring: grows without bound
    kinds, params = three(c=1e9, d=0.0)
    fast = chains(kinds, params)
    loop = fast.loop()
    loop.signals[fast.ext_slots] = [10.0, 0.0]
    r = loop.run(0.0, H, 1000, "jacobi", decimation=1, max_abs=1e6)
    p = r.problem
    assert p is not None and p.kind in ("output", "record")
    assert abs(p.value) > 1e6 and math.isfinite(p.value)
    assert np.abs(r.records[:, 1:]).max() <= 1e6
    assert len(r.records) == r.steps_done > 0
    assert str(p) == p.message and p.message.startswith("stopped at t = ")


def test_infinite_external_input_is_refused_by_the_fmu(chains):
    fast = chains(*three())
    loop = fast.loop()
    ext = np.zeros((20, 2))
    ext[:, 0] = 1.0
    ext[5, 0] = np.inf
    r = loop.run(0.0, H, 20, "gauss_seidel", ext_values=ext, decimation=2)
    p = r.problem
    assert p.kind == "status" and p.function == "fmi2SetReal"
    assert p.status == 3 and p.status_name == "fmi2Error"
    assert p.slave == 0 and p.step == 5 and p.time == pytest.approx(5 * H, abs=0)
    assert r.steps_done == 5 and len(r.records) == 2
    assert p.message == f"stopped at t = 0.005 : {fast.specs[0].name}: fmi2SetReal returned fmi2Error"
    assert any("not finite" in m for m in fast.insts[0].errors())


# ------------------------------------------------------------------ eval_step

def py_eval(chain, states, t, h, u0, u1, loop):
    y = []
    for i, s in enumerate(chain.specs):
        a, b = loop.u_offsets[i], loop.u_offsets[i + 1]
        s.fmu.setFMUstate(states[i])
        vr = list(s.in_vr)
        # the literal sequence: inputs at t, then derivatives or end values
        s.fmu.setReal(vr, list(u0[a:b]))
        if s.interpolate:
            s.fmu.setRealInputDerivatives(vr, [1] * len(vr), list((u1[a:b] - u0[a:b]) / h))
        else:
            s.fmu.setReal(vr, list(u1[a:b]))
        s.fmu.doStep(t, h, False)
        y += s.fmu.getReal(list(s.out_vr))
    return np.array(y)


@pytest.mark.parametrize("interpolate", [True, False])
def test_eval_step_matches_python(chains, interpolate):
    kinds, params = seven()
    fast = chains(kinds, params, interpolate=interpolate)
    ref = chains(kinds, params, interpolate=interpolate)
    ext = np.tile([20.0, -5.0], (40, 1))
    loop = fast.loop()
    r = loop.run(0.0, H, 40, "gauss_seidel", ext_values=ext)
    assert r.problem is None
    signals = np.zeros(ref.n_signals)
    py_run(ref, signals, 0.0, H, 40, "gauss_seidel", ext_values=ext)
    assert np.array_equal(signals, loop.signals)

    t = 40 * H
    assert loop.save_states() is None
    assert loop.save_states() is None          # handles reused
    states = [s.fmu.getFMUstate() for s in ref.specs]
    u0 = loop.signals[loop.u_slots]
    rng = np.random.default_rng(2)
    ys = []
    for it in range(3):
        u1 = u0 + rng.normal(0.0, 1e-3, size=u0.shape)
        y, p = loop.eval_step(t, H, u0, u1)
        assert p is None
        expect = py_eval(ref, states, t, H, u0, u1, loop)
        assert np.array_equal(y, expect)
        ys.append(y.copy())
    assert not np.array_equal(ys[0], ys[1])
    # the same candidate again gives the same outputs (states restored)
    y_again, _ = loop.eval_step(t, H, u0, u1, y=np.empty(loop.n_y))
    assert np.array_equal(y_again, ys[-1])
    # accept the last candidate: the FMUs are at t + H, the run continues
    loop.signals[loop.y_slots] = y_again
    r = loop.run(0.0, H, 5, "gauss_seidel", k0=41, refresh=False)
    assert r.problem is None and r.steps_done == 5
    assert loop.restore_states() is None
    for s, st in zip(ref.specs, states):
        s.fmu.freeFMUstate(st)
    loop.close()


def test_eval_step_problems(chains):
    fast = chains(*three())
    loop = fast.loop()
    loop.signals[fast.ext_slots] = [10.0, 0.0]
    loop.run(0.0, H, 3, "gauss_seidel")
    u = loop.signals[loop.u_slots]
    y, p = loop.eval_step(3 * H, H, u, u)
    assert p.kind == "argument" and p.function == "fmi2SetFMUstate" and p.slave == 0
    assert "save_states" in p.message
    assert loop.restore_states().kind == "argument"
    # refresh re-reads the outputs into the signals
    before = loop.signals.copy()
    loop.signals[loop.y_slots] = 0.0
    assert loop.refresh() is None
    assert np.array_equal(loop.signals, before)
    assert loop.save_states() is None
    bad = u.copy()
    bad[loop.u_offsets[1] + 2] = np.nan                 # spring's flange_b.phi at t + h
    y, p = loop.eval_step(3 * H, H, u, bad)
    assert p.kind == "status" and p.slave == 1
    assert p.function == "fmi2SetRealInputDerivatives" and p.status_name == "fmi2Error"
    # the saved state brings the spring back from state error
    y, p = loop.eval_step(3 * H, H, u, u)
    assert p is None and np.isfinite(y).all()
    y, p = loop.eval_step(3 * H, H, u, u, max_abs=1e-30)
    assert p.kind == "output" and p.slave == 0 and p.time == pytest.approx(4 * H, abs=0)
    with pytest.raises(ValueError):
        loop.eval_step(3 * H, H, u[:-1], u)
    loop.close()


# ------------------------------------------------------------------ statuses (fake FMU)

_SET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint),
                        ctypes.c_size_t, ctypes.POINTER(ctypes.c_double))
_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                         ctypes.c_int)


def fake_fmu(step_status, rec_value=lambda t: t):
    """An FMU made of ctypes callbacks: one input (vr 0), one output (vr 1,
    = last input), one recorded variable (vr 2)."""
    state = SimpleNamespace(u=0.0, t=0.0, calls=[], status=list(step_status))

    def set_real(c, vr, n, v):
        state.calls.append(("set", [vr[i] for i in range(n)]))
        state.u = v[0]
        return 0

    def get_real(c, vr, n, v):
        for i in range(n):
            v[i] = state.u if vr[i] == 1 else rec_value(state.t)
        return 0

    def do_step(c, t, h, no_set):
        state.calls.append(("step", t, h, no_set))
        state.t = t + h
        return state.status.pop(0) if state.status else 0

    dll = SimpleNamespace(fmi2SetReal=_SET(set_real), fmi2GetReal=_SET(get_real),
                          fmi2DoStep=_STEP(do_step))
    return SimpleNamespace(dll=dll, component=0x1234, state=state)


def test_warning_passes_discard_stops():
    fmu = fake_fmu([0, 1, 1, 2, 0])
    loop = FastLoop([SlaveSpec(fmu, [0], [0], [1], [1], [2], name="fake",
                               rec_names=["x"])], 2)
    loop.signals[0] = 7.0
    r = loop.run(1.0, 0.5, 10, "gauss_seidel")
    assert r.steps_done == 3
    p = r.problem
    assert (p.kind, p.function, p.status, p.status_name) == ("status", "fmi2DoStep", 2,
                                                              "fmi2Discard")
    assert p.time == 2.5 and p.step == 3
    assert np.array_equal(r.records, [[1.5, 1.5], [2.0, 2.0], [2.5, 2.5]])
    assert loop.signals[1] == 7.0
    assert fmu.state.calls[:2] == [("set", [0]), ("step", 1.0, 0.5, 0)]
    assert loop.save_states().kind == "unsupported"     # no fmi2GetFMUstate
    assert "fmi2GetFMUstate is not available" in loop.save_states().message


def test_nonfinite_record():
    fmu = fake_fmu([], rec_value=lambda t: np.nan if t > 1.7 else t)
    loop = FastLoop([SlaveSpec(fmu, [0], [0], [1], [1], [2], name="fake",
                               rec_names=["x"])], 2)
    r = loop.run(0.0, 0.5, 10, "jacobi", decimation=2)
    p = r.problem
    assert p.kind == "record" and p.variable == "x" and math.isnan(p.value)
    assert p.time == 2.0 and r.steps_done == 3 and np.array_equal(r.records, [[1.0, 1.0]])
    assert p.message == "stopped at t = 2 : fake.x = nan"


def test_spec_validation():
    fmu = fake_fmu([])
    with pytest.raises(ValueError, match="written by"):
        FastLoop([SlaveSpec(fmu, [0], [0], [1, 2], [1, 1])], 2)
    with pytest.raises(ValueError, match="outside"):
        FastLoop([SlaveSpec(fmu, [0], [5], [1], [1])], 2)
    with pytest.raises(ValueError, match="external slot"):
        FastLoop([SlaveSpec(fmu, [0], [0], [1], [1])], 2, ext_slots=[1])
    loop = FastLoop([SlaveSpec(fmu, [0], [0], [1], [1])], 2, ext_slots=[0])
    with pytest.raises(ValueError, match="ext_values"):
        loop.run(0.0, 0.1, 3, "jacobi", ext_values=np.zeros(2))
    with pytest.raises(ValueError, match="algorithm"):
        loop.run(0.0, 0.1, 3, "newton")


# ------------------------------------------------------------------ build

def test_build_cache_and_failure(tmp_path, monkeypatch):
    monkeypatch.setenv("TRACDYN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(fastlib, "_lib", None)
    path = fastloop.library_path()
    lib = fastloop.load_library()
    assert path.exists() and path.parent == tmp_path / "cache"
    assert lib.tdm_abi_version() == fastloop.ABI_VERSION
    assert [p.name for p in path.parent.iterdir()] == [path.name]    # no temporary left

    cc = os.environ.get("CC", "cc")
    monkeypatch.setenv("CC", f"{cc} -include /nonexistent/header.h")
    assert fastloop.library_path() != path           # the command is part of the name
    monkeypatch.setattr(fastlib, "_lib", None)
    with pytest.raises(FastLoopUnavailable, match="nonexistent/header.h") as e:
        fastloop.load_library()
    assert "failed" in str(e.value)
    assert [p.name for p in path.parent.iterdir()] == [path.name]

    monkeypatch.setenv("CC", "/nonexistent/compiler")
    with pytest.raises(FastLoopUnavailable, match="cannot run the C compiler"):
        fastloop.load_library()
