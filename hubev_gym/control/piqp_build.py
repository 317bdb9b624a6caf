"""piqp's portable build: the same QP iterates on every x86-64 CPU.

piqp's wheel carries three builds of one solver: ``piqp_python`` for any x86-64 CPU,
``piqp_python_avx2`` and ``piqp_python_avx512``; ``import piqp`` loads the widest the CPU runs.
Their Eigen kernels sum in different orders, so one problem gives solutions that differ by
~1e-11 between builds (200 random dense QPs of 12 variables: 2,284 of 2,400 components differ),
and an MPC or allocation episode carries that into its pinned digits. The simulator therefore
solves with :data:`BUILD` wherever the CPU: :func:`piqp_module` is the only way it imports piqp
(docs/design.md, "Numbers that reproduce"). The portable build costs no measurable speed on these
problem sizes (``hubev-bench``). ``solver: qpsolvers`` of the MPC goes through qpsolvers'
``import piqp`` and is not CPU-independent.
"""

from __future__ import annotations

import importlib
from types import ModuleType

BUILD = "piqp_python"
"""The piqp extension module the simulator uses (the build for any x86-64 CPU)."""


def piqp_module() -> ModuleType:
    """The :data:`BUILD` module of piqp (``DenseSolver``, ``PIQP_SOLVED``, ...)."""
    return importlib.import_module(f"piqp.{BUILD}")
