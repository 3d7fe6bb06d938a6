"""Builds and runs the C tests of the hand-written FMI 2.0 runtime.

The runtime (tracdyn/runtime/*.c) is compiled with hand-written fixture
models (tests/runtime/fixture*, no Python generator involved):

* into the test executables tests/runtime/test_runtime.c + test_api.c and
  tests/runtime/test_static.c, which print PASS/FAIL lines and exit non-zero
  on failure;
* into a shared library Fixture.so, checked with ``nm -D`` (every FMI 2.0
  Co-Simulation function exported, nothing else) and ``readelf -d`` (no
  libpython), then zipped with a hand-written modelDescription.xml and run
  in FMPy as an independent importer.
"""
import math
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNTIME = ROOT / "tracdyn" / "runtime"
TESTS = ROOT / "tests" / "runtime"

# The flags every FMU binary is built with (see the runtime report).
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2"]

FMI2_CS_FUNCTIONS = [
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging",
    "fmi2Instantiate", "fmi2FreeInstance", "fmi2SetupExperiment",
    "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
    "fmi2Terminate", "fmi2Reset",
    "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString",
    "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString",
    "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus",
    "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def runtime_sources():
    return sorted(str(p) for p in RUNTIME.glob("*.c"))


def includes(fixture):
    return [f"-I{TESTS / fixture}", f"-I{RUNTIME}", f"-I{RUNTIME / 'fmi2'}"]


def compile_c(args, cwd):
    proc = subprocess.run(["gcc", *args], cwd=cwd, capture_output=True, text=True)
    assert proc.returncode == 0, f"gcc {' '.join(args)}\n{proc.stdout}{proc.stderr}"


def run(cmd):
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    print(proc.stdout)
    print(proc.stderr)
    return proc


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    return tmp_path_factory.mktemp("runtime_build")


@pytest.fixture(scope="module")
def runtime_tests_exe(build):
    exe = build / "test_runtime"
    compile_c([*CFLAGS, *includes("fixture"), *runtime_sources(),
               str(TESTS / "fixture" / "model.c"), str(TESTS / "harness.c"),
               str(TESTS / "test_runtime.c"), str(TESTS / "test_api.c"),
               "-o", str(exe), "-lm"], build)
    return exe


@pytest.fixture(scope="module")
def shared_lib(build):
    so = build / "Fixture.so"
    compile_c([*CFLAGS, "-fPIC", "-shared", *includes("fixture"), *runtime_sources(),
               str(TESTS / "fixture" / "model.c"), "-o", str(so), "-lm"], build)
    return so


def test_c_runtime_tests_pass(runtime_tests_exe):
    proc = run([str(runtime_tests_exe)])
    assert proc.returncode == 0, "C runtime tests failed (see FAIL lines above)"
    assert "FAIL" not in proc.stdout
    assert ", 0 failed" in proc.stdout


def test_state_continues_in_another_process(runtime_tests_exe, build):
    state = build / "state.bin"
    assert run([str(runtime_tests_exe), "--write-state", str(state)]).returncode == 0
    proc = run([str(runtime_tests_exe), "--read-state", str(state)])
    assert proc.returncode == 0 and "PASS" in proc.stdout


@pytest.mark.parametrize("variant", [[], ["-DSTATIC_NO_EVENTS"]],
                         ids=["one-indicator", "nothing"])
def test_model_without_states(build, variant):
    exe = build / ("test_static" + "".join(v.lower() for v in variant))
    compile_c([*CFLAGS, *variant, *includes("fixture_static"), *runtime_sources(),
               str(TESTS / "fixture_static" / "model.c"), str(TESTS / "harness.c"),
               str(TESTS / "test_static.c"), "-o", str(exe), "-lm"], build)
    proc = run([str(exe)])
    assert proc.returncode == 0 and ", 0 failed" in proc.stdout


def exported_symbols(so):
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)],
                         capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines()
            if len(line.split()) >= 3 and line.split()[1] in "TtDdBbRr"}


@pytest.mark.skipif(shutil.which("nm") is None, reason="needs nm")
def test_shared_library_exports_exactly_fmi2_cs(shared_lib):
    symbols = exported_symbols(shared_lib)
    missing = [f for f in FMI2_CS_FUNCTIONS if f not in symbols]
    assert not missing, f"not exported: {missing}"
    extra = sorted(s for s in symbols if s not in FMI2_CS_FUNCTIONS and not s.startswith("_"))
    assert not extra, f"internal symbols leak out of the FMU binary: {extra}"
    assert "fmi2GetDerivatives" not in symbols  # CS only: no Model Exchange


@pytest.mark.skipif(shutil.which("readelf") is None, reason="needs readelf")
def test_shared_library_needs_no_python(shared_lib):
    dyn = subprocess.run(["readelf", "-d", str(shared_lib)],
                         capture_output=True, text=True, check=True).stdout
    needed = [line for line in dyn.splitlines() if "(NEEDED)" in line]
    assert needed, dyn
    assert not any("python" in line.lower() for line in needed), needed
    libs = {line.split("[")[1].split("]")[0] for line in needed}
    assert libs <= {"libm.so.6", "libc.so.6"}, libs


@pytest.fixture(scope="module")
def fixture_fmu(shared_lib, build):
    fmu = build / "Fixture.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(TESTS / "fixture" / "modelDescription.xml", "modelDescription.xml")
        z.write(shared_lib, "binaries/linux64/Fixture.so")
    return fmu


def test_fmpy_validates_and_simulates(fixture_fmu):
    fmpy = pytest.importorskip("fmpy")
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fixture_fmu)) == []
    A, w = 0.01, math.sqrt(1000.0 * 3.0 / 2.0)
    res = fmpy.simulate_fmu(str(fixture_fmu), stop_time=0.2, output_interval=1e-3,
                            start_values={"phi1": A, "solver.rtol": 1e-9},
                            output=["phi1", "phi2"])
    err = max(abs(p1 - p2 - A * math.cos(w * t))
              for t, p1, p2 in zip(res["time"], res["phi1"], res["phi2"]))
    assert len(res) == 201 and err < 1e-7


def test_fmpy_state_serialization(fixture_fmu):
    """A state serialized through FMPy continues identically in a new instance."""
    pytest.importorskip("fmpy")
    from tracdyn.instance import FMICallException, FmuInstance

    a, b = FmuInstance(fixture_fmu, name="a"), FmuInstance(fixture_fmu, name="b")
    try:
        a.initialize(phi1=0.01)
        a.run(0.1, 1e-3, [])                                        # 100 steps
        blob = a.slave.serializeFMUstate(a.slave.getFMUstate())
        t_state = a.time
        _, expect = a.run(t_state + 0.05, 1e-3, ["phi1", "w2"])      # 50 more
        b.setup(0.0, None, None)
        b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
        b.time = t_state
        _, got = b.run(t_state + 0.05, 1e-3, ["phi1", "w2"])
        assert all(np.array_equal(got[name], expect[name]) for name in expect)
        with pytest.raises(FMICallException):
            b.slave.deSerializeFMUstate(blob[:-8])
        messages = [m for _, _, m in b.messages]
        assert any("truncated" in m for m in messages), messages
    finally:
        a.close()
        b.close()
