"""Former home of the monolithic reference, now ``tracdyn.assembly``.

Transitional: only ``tests/test_chain.py`` still imports this path. Once it
imports ``tracdyn.assembly``, delete this file: the master itself never
imports it (``import tracdyn.master`` loads no component and no builder).
"""
from ..assembly import monolithic_export, monolithic_parts, monolithic_topology

__all__ = ["monolithic_export", "monolithic_parts", "monolithic_topology"]
