"""Shared fixtures: the shipped FMUs (built once per session into fmus/) and
FMUs of test-only components (built into a temporary folder)."""
from __future__ import annotations

from pathlib import Path

import pytest

from tracdyn.builder import build_fmu, ensure_fmus, exports_by_name

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = exports_by_name()          # FMU name -> export of every shipped component


@pytest.fixture(scope="session")
def shipped_fmus():
    """Build (or reuse, when up to date) every shipped FMU in fmus/."""
    return ensure_fmus(out_dir=ROOT / "fmus")


@pytest.fixture(scope="session")
def build_test_fmu(tmp_path_factory):
    """Build an FMU of a test-only export into a session temporary folder."""
    out = tmp_path_factory.mktemp("test-fmus")
    cache = {}

    def build(export):
        if export.name not in cache:
            cache[export.name] = build_fmu(export, out, force=True).path
        return cache[export.name]

    return build
