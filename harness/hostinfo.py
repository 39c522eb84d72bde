"""Facts about the machine a benchmark ran on, recorded in every ``bench ... --json`` object.

The project's figures are compared across commits and hosts; two hosts with the same core count
can still differ in speed and in floating-point results. Seeded 3-DoF runs reproduce bit for bit
on one kind of CPU, but BLAS and SIMD kernels are chosen by instruction set (AVX2 or AVX-512), so
the same seed can train another run on another host: seed 0 of ``curriculum/full_margin_fpa_t2.toml``
took 8,940,544 steps to the curriculum's end on two hosts and 8,745,984 on a third, whose CPU
features were not recorded then. These fields say which case a result is.
"""

from __future__ import annotations

import os
import platform
import sys

#: x86 SIMD flags of ``/proc/cpuinfo`` that select kernels in torch, numpy and numba.
_SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512_vnni", "avx512_bf16", "amx_tile")


def cpuinfo(path: str = "/proc/cpuinfo") -> tuple[str | None, list[str]]:
    """(model name, the flags of :data:`_SIMD_FLAGS` present) of the first CPU in ``path``; (None, []) without it."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError:
        return None, []
    model: str | None = None
    flags: set[str] = set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and model is None:
            model = value.strip()
        elif key == "flags" and not flags:
            flags = set(value.split())
    return model, [f for f in _SIMD_FLAGS if f in flags]


def host_facts() -> dict[str, object]:
    """``cpu_count``, ``cpu_model``, ``cpu_simd`` and, when torch is imported, ``torch_cpu_capability``.

    ``torch_cpu_capability`` is the kernel set torch dispatches to (``"AVX2"``, ``"AVX512"``, ...);
    it is read only if the caller has imported torch already, so ``bench env`` stays torch-free.
    """
    model, simd = cpuinfo()
    facts: dict[str, object] = {
        "cpu_count": os.cpu_count(),
        "cpu_model": model or platform.processor() or None,
        "cpu_simd": simd,
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        get = getattr(getattr(torch.backends, "cpu", None), "get_cpu_capability", None)
        facts["torch_cpu_capability"] = get() if callable(get) else None
    return facts
