"""Every numba kernel of the package compiles without fast-math.

With fast-math flags (reassoc, contract, afn) LLVM's rewrites depend on the compilation context: a kernel
compiled in the process and the same kernel loaded from numba's on-disk cache returned results that differed
in the last bits, and in closed loop one seed gave two different episodes (a cold and a warm cache). The
benchmark's "the same seed gives the same results on any machine" needs IEEE arithmetic in every kernel.
"""

from __future__ import annotations

import importlib
import pkgutil

import numba
from numba.core.registry import CPUDispatcher

import zestnav


def _dispatchers():
    seen = {}
    for info in pkgutil.walk_packages(zestnav.__path__, prefix="zestnav."):
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == info.name:
                seen[f"{info.name}.{name}"] = obj
    return seen


def _fastmath_kernels(kernels):
    """The kernels of ``{name: dispatcher}`` compiled with fast-math flags, with their flags."""
    return {name: d.targetoptions["fastmath"] for name, d in kernels.items() if d.targetoptions.get("fastmath")}


def test_the_package_has_numba_kernels_and_none_uses_fastmath():
    kernels = _dispatchers()
    # the walk finds the kernels of every stage (a walk that found nothing would pass vacuously)
    stages = {name.split(".")[1] for name in kernels}
    assert {"control", "mapping", "planning", "risk", "sim", "perception"} <= stages
    assert len(kernels) > 50
    assert _fastmath_kernels(kernels) == {}


def test_the_check_sees_a_fastmath_kernel():
    # the same check on a kernel that does use fast-math (and on one that does not)
    @numba.njit(fastmath={"reassoc"})
    def fast(x):
        return x + 1.0

    @numba.njit
    def exact(x):
        return x + 1.0

    assert _fastmath_kernels({"fast": fast, "exact": exact}) == {"fast": {"reassoc"}}
