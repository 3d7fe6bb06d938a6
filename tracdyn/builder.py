"""flatten -> generate -> compile -> zip: one FMI 2.0 Co-Simulation FMU per export.

The FMU holds ``modelDescription.xml``, ``binaries/<platform>/<name>.<ext>`` and
``sources/`` (generated config.h/model.c, the hand-written runtime and the FMI
headers), from which ``fmpy.build.build_platform_binary`` or any C99 compiler
rebuilds the binary on another platform.
"""
from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import os
import shutil
import subprocess
import tempfile
import time as _time
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

from . import __version__, toolchain
from .codegen.c_code import config_h, model_c
from .codegen.model_description import model_description
from .codegen.variables import build_table
from .dsl import Component, Export, ModelError, compile_model
from .dsl.component import Registry
from .toolchain import fmu_command as compiler_command

PACKAGE_DIR = Path(__file__).resolve().parent
RUNTIME_DIR = PACKAGE_DIR / "runtime"
GUID_NAMESPACE = uuid.UUID("6f1c7a52-2b8e-4a55-9d0b-5e2f1b7d3c11")


class BuildError(Exception):
    """Compiling an FMU failed; carries the compiler's output."""

    def __init__(self, name: str, message: str, output: str = ""):
        super().__init__(f"{name}: {message}" + (f"\n{output}" if output else ""))
        self.name = name
        self.output = output


@dataclass
class BuildResult:
    name: str
    path: Path
    status: str          # "built" | "up to date"
    seconds: float


def platform_folder() -> tuple[str, str]:
    """FMI 2.0 binaries folder and shared-library suffix of this machine."""
    try:
        return toolchain.platform_folder(), toolchain.library_suffix()
    except toolchain.ToolchainError as exc:
        raise BuildError("platform", str(exc)) from exc


def runtime_files() -> list[Path]:
    """The hand-written runtime: every .c/.h of tracdyn/runtime plus the FMI
    headers (tests of the runtime are not part of it)."""
    files = sorted(p for p in RUNTIME_DIR.glob("*") if p.suffix in (".c", ".h"))
    files += sorted((RUNTIME_DIR / "fmi2").glob("*.h"))
    return files


def _component_sources(export: Export) -> list[Path]:
    """Source files of every component class the export uses."""
    registry = Registry()
    root = export.instantiate()
    root._elaborate("", registry)
    classes = set()
    for comp in registry.components:
        classes.update(k for k in type(comp).__mro__ if issubclass(k, Component) and k is not Component)
    for conn in registry.connectors:
        classes.update(type(conn).__mro__[:-1])
    files = set()
    for klass in classes:
        try:
            files.add(Path(inspect.getsourcefile(klass)).resolve())
        except (TypeError, OSError):
            pass
    if export.source_file:
        files.add(Path(export.source_file).resolve())
    return sorted(files)


def fingerprint(export: Export) -> str:
    """Hash of everything the FMU is made from: the library (Python and C), the
    component sources, the export settings and the compiler command."""
    h = hashlib.sha256()
    h.update(__version__.encode())
    for path in sorted(PACKAGE_DIR.rglob("*")):
        if path.suffix in (".py", ".c", ".h") and "__pycache__" not in path.parts:
            h.update(str(path.relative_to(PACKAGE_DIR)).encode())
            h.update(path.read_bytes())
    for path in _component_sources(export):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    settings = {k: v for k, v in vars(export).items() if k not in ("component", "source_file")}
    settings["component"] = f"{export.component.__module__}.{export.component.__qualname__}"
    h.update(json.dumps(settings, sort_keys=True, default=repr).encode())
    h.update(" ".join(compiler_command()).encode())
    return h.hexdigest()


def _stored_fingerprint(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as zf:
            return json.loads(zf.comment.decode()).get("fingerprint")
    except (OSError, zipfile.BadZipFile, ValueError, AttributeError):
        return None


def generate_sources(export: Export, directory: Path, guid: str) -> tuple[list[str], str]:
    """Write sources/ (generated and runtime files) into ``directory``; returns
    the list of C files to compile and the text of modelDescription.xml."""
    model = compile_model(export)
    table = build_table(model, export)
    source = _display_source(export)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "config.h").write_text(config_h(model, table, guid, source))
    (directory / "model.c").write_text(model_c(model, table, source))
    for path in runtime_files():
        shutil.copy2(path, directory / path.name)
    c_files = sorted(p.name for p in directory.glob("*.c"))
    xml = model_description(model, table, guid, c_files)
    return c_files, xml


def _display_source(export: Export) -> str:
    try:
        return str(Path(export.source_file).resolve().relative_to(Path.cwd()))
    except ValueError:
        return Path(export.source_file).name or export.component.__module__


def compile_binary(name: str, sources_dir: Path, c_files: list[str], target: Path):
    target.parent.mkdir(parents=True, exist_ok=True)
    command = compiler_command() + ["-I", str(sources_dir), "-o", str(target)] \
        + [str(sources_dir / f) for f in c_files] + ["-lm"]
    try:
        proc = subprocess.run(command, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise BuildError(name, f"C compiler not found ({command[0]}); set CC") from exc
    if proc.returncode != 0:
        raise BuildError(name, "the C compiler failed:\n  " + " ".join(command),
                         proc.stdout + proc.stderr)


def build_fmu(export: Export, out_dir: str | Path = "fmus", force: bool = False) -> BuildResult:
    """Build one FMU into ``out_dir`` unless it is up to date."""
    start = _time.perf_counter()
    out_dir = Path(out_dir)
    target = out_dir / f"{export.name}.fmu"
    fp = fingerprint(export)
    if not force and target.exists() and _stored_fingerprint(target) == fp:
        return BuildResult(export.name, target, "up to date", _time.perf_counter() - start)
    guid = "{" + str(uuid.uuid5(GUID_NAMESPACE, export.name + fp)) + "}"
    folder, suffix = platform_folder()
    with tempfile.TemporaryDirectory(prefix=f"tracdyn-{export.name}-") as tmp:
        tmp = Path(tmp)
        c_files, xml = generate_sources(export, tmp / "sources", guid)
        (tmp / "modelDescription.xml").write_text(xml)
        compile_binary(export.name, tmp / "sources", c_files,
                       tmp / "binaries" / folder / f"{export.name}{suffix}")
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(prefix=f".{export.name}.", suffix=".fmu.part", dir=out_dir)
        os.close(fd)
        try:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
                for path in sorted(tmp.rglob("*")):
                    if path.is_file():
                        zf.write(path, path.relative_to(tmp).as_posix())
                zf.comment = json.dumps({"fingerprint": fp,
                                         "tool": f"tracdyn {__version__}"}).encode()
            os.chmod(partial, 0o644)          # mkstemp makes it private
            os.replace(partial, target)
        except BaseException:
            Path(partial).unlink(missing_ok=True)
            raise
    return BuildResult(export.name, target, "built", _time.perf_counter() - start)


def discover_exports(package: str = "components") -> list[Export]:
    """Every ``EXPORTS`` entry of every module below ``package``."""
    import pkgutil
    pkg = importlib.import_module(package)
    exports: list[Export] = []
    for info in sorted(pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."),
                       key=lambda i: i.name):
        module = importlib.import_module(info.name)
        for export in getattr(module, "EXPORTS", []):
            if not isinstance(export, Export):
                raise ModelError(f"{info.name}.EXPORTS holds {export!r}, not an fmu(...) export")
            exports.append(export)
    names = [e.name for e in exports]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ModelError(f"two exports share the FMU name(s) {dupes}")
    return exports


def exports_by_name(names=None, package: str = "components") -> dict[str, Export]:
    """The exports below ``package`` by FMU name: every one (in module order)
    when ``names`` is None, else the named ones in the order given. An
    unknown name is a BuildError that names it and lists the known ones."""
    exports = {e.name: e for e in discover_exports(package)}
    if names is None:
        return exports
    names = [names] if isinstance(names, str) else list(names)
    unknown = [n for n in names if n not in exports]
    if unknown:
        raise BuildError(", ".join(unknown), f"no component in {package} exports an FMU of this "
                                             f"name; known: {', '.join(sorted(exports))}")
    return {n: exports[n] for n in names}


def ensure_fmus(names=None, out_dir: str | Path = "fmus", force: bool = False,
                progress=None) -> dict[str, Path]:
    """Build, or reuse where up to date, the named shipped FMUs (every export
    of ``components`` when ``names`` is None) in ``out_dir``; returns FMU name
    -> path of the .fmu. ``progress``, if given, is called with the
    BuildResult of each FMU. An unknown name is a BuildError naming it and the
    known names; a failed build raises (BuildError, ModelError) at once."""
    paths = {}
    for name, export in exports_by_name(names).items():
        result = build_fmu(export, out_dir, force=force)
        if progress is not None:
            progress(result)
        paths[name] = result.path
    return paths
