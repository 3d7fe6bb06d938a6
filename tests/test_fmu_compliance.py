"""Every shipped FMU: validation clean, no libpython, runs its default
experiment in FMPy, gives the same results in libcosim, and rebuilds from
its sources/."""
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import SHIPPED
from tracdyn.instance import FmuInstance

NAMES = sorted(SHIPPED)


def input_values(md):
    """Distinct, non-zero values for every Real input, so that outputs move."""
    return {v.name: 0.1 * (k + 1) for k, v in enumerate(
        v for v in md.modelVariables if v.causality == "input" and v.type == "Real")}


def observed(md):
    """Real outputs and Real states/discrete variables (libcosim's observer
    reads them by type, so the comparison keeps to Reals)."""
    return [v.name for v in md.modelVariables if v.type == "Real" and (
        v.causality == "output" or (v.causality == "local" and v.derivative is None
                                    and v.initial == "exact"))]


def fmpy_run(path, md, steps=50):
    h = float(md.defaultExperiment.stepSize)
    inst = FmuInstance(path)
    try:
        inst.initialize(**input_values(md))
        _, y = inst.run(steps * h, h, observed(md))
    finally:
        inst.close()
    return {k: v[-1] for k, v in y.items()}


@pytest.mark.parametrize("name", NAMES)
def test_validates_clean(shipped_fmus, name):
    assert validate_fmu(str(shipped_fmus[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_binary_does_not_link_python(shipped_fmus, name, tmp_path):
    with zipfile.ZipFile(shipped_fmus[name]) as zf:
        zf.extract(f"binaries/linux64/{name}.so", tmp_path)
    so = tmp_path / "binaries" / "linux64" / f"{name}.so"
    dynamic = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True).stdout
    needed = [line for line in dynamic.splitlines() if "NEEDED" in line]
    assert needed and not any("python" in line.lower() for line in needed), needed
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(so)], capture_output=True,
                               text=True).stdout
    assert not any(sym.split()[-1].startswith("Py") for sym in undefined.splitlines() if sym.split())


@pytest.mark.parametrize("name", NAMES)
def test_runs_its_default_experiment_in_fmpy(shipped_fmus, name):
    result = simulate_fmu(str(shipped_fmus[name]), fmi_type="CoSimulation")
    md = read_model_description(str(shipped_fmus[name]))
    assert len(result) >= 2
    assert result["time"][-1] == pytest.approx(float(md.defaultExperiment.stopTime))


@pytest.mark.parametrize("name", NAMES)
def test_same_results_in_libcosim(shipped_fmus, name):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    path = shipped_fmus[name]
    md = read_model_description(str(path))
    expected = fmpy_run(path, md)
    step = float(md.defaultExperiment.stepSize)
    steps = 50
    execution = CosimExecution.from_step_size(step_size=int(round(step * 1e9)))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name="slave"))
    variables = {v.name: v for v in md.modelVariables}
    for vname, value in input_values(md).items():
        execution.real_initial_value(index, variables[vname].valueReference, value)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.simulate_until(target_time=int(round(steps * step * 1e9)))
    refs = [variables[n].valueReference for n in expected]
    got = dict(zip(expected, observer.last_real_values(index, refs)))
    for vname, value in expected.items():
        assert got[vname] == pytest.approx(value, rel=1e-9, abs=1e-12), vname


@pytest.mark.parametrize("name", NAMES)
def test_rebuilds_from_its_sources(shipped_fmus, name, tmp_path):
    from fmpy.build import build_platform_binary
    if shutil.which("cmake") is None:
        pytest.skip("cmake is needed by fmpy.build")
    path = shipped_fmus[name]
    md = read_model_description(str(path))
    unzipdir = tmp_path / "fmu"
    extract(str(path), str(unzipdir))
    shutil.rmtree(unzipdir / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(str(unzipdir), build_dir=str(tmp_path / "build"))
    assert (unzipdir / "binaries" / "linux64" / f"{name}.so").exists()
    rebuilt = tmp_path / f"{name}.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzipdir)
    shutil.move(str(rebuilt.with_suffix(".zip")), rebuilt)
    a, b = fmpy_run(path, md), fmpy_run(rebuilt, md)
    for vname in a:
        assert np.isclose(a[vname], b[vname], rtol=1e-9, atol=1e-12), vname
