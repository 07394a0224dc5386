"""The machine a figure is measured on: CPU model, cores, the ISA features that decide
which kernels are fast, torch's view of them, the GPU and the load average.

Speed depends on the host far more than on anything else (an AVX2-only EPYC emulates
bfloat16, ~190x slower than float32, where an AVX512-BF16 / AMX Xeon doubles its speed), so
every benchmark script prints :func:`describe` beside its figures (and :func:`load_line`
after them), and the speed options of :mod:`synthcap.predict.speed` check
:func:`cpu_features` before they are used.

Features are named as Linux's ``/proc/cpuinfo`` flags name them (``avx2``, ``avx512f``,
``avx512_bf16``, ``avx512_vnni``, ``avx_vnni``, ``amx_tile``, ``amx_bf16``, ``amx_int8``,
``fma``); where ``/proc/cpuinfo`` is not there (macOS, Windows) torch's own queries
(``torch.cpu._is_*_supported``) give the ones it knows.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

# The ISA features that decide which CPU kernels are fast, in the order they are printed.
FEATURES = ("avx2", "fma", "avx512f", "avx512_vnni", "avx_vnni", "avx512_bf16", "amx_tile", "amx_bf16", "amx_int8")
# torch's capability queries (torch.cpu) and the feature each one reports.
_TORCH_QUERIES = {"_is_avx2_supported": "avx2", "_is_avx512_supported": "avx512f", "_is_vnni_supported": "avx512_vnni",
                  "_is_avx512_bf16_supported": "avx512_bf16", "_is_amx_tile_supported": "amx_tile"}
CPUINFO = Path("/proc/cpuinfo")


@dataclass(frozen=True)
class Host:
    """What :func:`describe` prints.

    cpu_model: the CPU's model name. logical_cpus: CPUs of the machine; usable_cpus: those
    this process may run on (affinity / container limit). features: the :data:`FEATURES` it
    has. torch_kernels: the vector ISA torch's CPU kernels were dispatched to (``AVX2``,
    ``AVX512``, ``DEFAULT``). torch_threads: torch's intra-op threads. gpu: the CUDA device's
    name (None: none). load: the 1, 5 and 15 minute load averages (None where unknown).
    """

    cpu_model: str
    logical_cpus: int
    usable_cpus: int
    features: frozenset[str]
    torch_kernels: str
    torch_threads: int
    gpu: str | None
    load: tuple[float, float, float] | None


def _cpuinfo() -> dict[str, str]:
    """The first processor's ``key: value`` lines of /proc/cpuinfo ({} where there is none)."""
    try:
        text = CPUINFO.read_text()
    except OSError:
        return {}
    fields: dict[str, str] = {}
    for line in text.split("\n\n", 1)[0].splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    return fields


@lru_cache(maxsize=1)
def cpu_features() -> frozenset[str]:
    """The :data:`FEATURES` this CPU has (cached: they do not change while running)."""
    flags = set(_cpuinfo().get("flags", "").split())
    found = {f for f in FEATURES if f in flags}
    import torch  # deferred: torch is heavy (load_line and load_average do without it)

    for query, feature in _TORCH_QUERIES.items():
        check = getattr(torch.cpu, query, None)
        if check is not None and check():
            found.add(feature)
    return frozenset(found)


def load_average() -> tuple[float, float, float] | None:
    """The 1, 5 and 15 minute load averages (None where the OS does not give them)."""
    try:
        return os.getloadavg()
    except (OSError, AttributeError):
        return None


def host() -> Host:
    """The :class:`Host` this process runs on, now (the load changes between calls)."""
    import torch  # deferred: torch is heavy (load_line and load_average do without it)

    model = _cpuinfo().get("model name") or platform.processor() or platform.machine() or "unknown CPU"
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return Host(model, os.cpu_count() or usable, usable, cpu_features(), torch.backends.cpu.get_cpu_capability(),
                torch.get_num_threads(), gpu, load_average())


def _load_text(load: tuple[float, float, float] | None) -> str:
    return "unknown" if load is None else " ".join(f"{x:.2f}" for x in load)


def describe(h: Host | None = None) -> str:
    """One line naming the host.

    E.g. ``host: AMD EPYC, 2 CPUs (2 usable); ISA avx2 fma (no avx512f avx512_vnni ...); torch
    2.13.0 AVX2 kernels, 1 thread; no GPU; load average 1.52 2.31 1.80 (1/5/15 min)``.

    Args:
        h: the host to describe; None measures this one now (:func:`host`).

    Returns:
        The line, without a newline.
    """
    import torch  # deferred: torch is heavy (load_line and load_average do without it)

    h = host() if h is None else h
    has = [f for f in FEATURES if f in h.features]
    lacks = [f for f in FEATURES if f not in h.features]
    isa = " ".join(has) or "none of " + " ".join(FEATURES)
    if has and lacks:
        isa += f" (no {' '.join(lacks)})"
    threads = f"{h.torch_threads} thread{'s' if h.torch_threads != 1 else ''}"
    return (f"host: {h.cpu_model}, {h.logical_cpus} CPUs ({h.usable_cpus} usable); ISA {isa}; torch {torch.__version__} "
            f"{h.torch_kernels} kernels, {threads}; {'GPU ' + h.gpu if h.gpu else 'no GPU'}; "
            f"load average {_load_text(h.load)} (1/5/15 min)")


def load_line() -> str:
    """``load average now: 1.52 2.31 1.80`` (print it after a run's figures)."""
    return f"load average now: {_load_text(load_average())} (1/5/15 min)"


def mean_call_ms(fn: Callable[[], object], repeats: int) -> float:
    """Mean wall milliseconds of ``fn()`` over ``repeats`` calls, after one warm-up call."""
    fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e3
