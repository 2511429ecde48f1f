"""Does this CPU compute bfloat16 natively? (AMX-BF16 or AVX512-BF16.)

Without either, torch emulates bf16 matmuls by converting to float32 and back, which made
``bf16=true`` about 3x *slower* than float32 on a Xeon without them (docs/BENCHMARK_TRAIN.md).
So the agents use bf16 only where it is native: ``resolve_bf16(True)`` warns and returns False
elsewhere, and training runs in float32.

The evidence: the CPU flags in /proc/cpuinfo (``amx_bf16``, ``avx512_bf16``), and torch's own
dispatch level (``torch.backends.cpu.get_cpu_capability()``: "AVX512" or "AMX" variants mean
its kernels use them; "AVX2"/"DEFAULT" mean they do not). torch-free unless asked for its
capability, and a missing /proc (macOS) counts as "no flags".
"""
from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

NATIVE_FLAGS = ("amx_bf16", "avx512_bf16")
"""/proc/cpuinfo flags that mean bf16 matmuls run in hardware."""


class Bf16FallbackWarning(UserWarning):
    """bf16 was asked for on a CPU that would only emulate it; float32 runs instead."""


@dataclass(frozen=True)
class Bf16Support:
    native: bool
    flags: tuple[str, ...]
    """Which of NATIVE_FLAGS the CPU reports."""
    torch_capability: str | None
    """torch.backends.cpu.get_cpu_capability(), or None when torch was not consulted."""

    def describe(self) -> str:
        where = ", ".join(self.flags) if self.flags else "no AMX-BF16 / AVX512-BF16"
        cap = f"; torch kernels {self.torch_capability}" if self.torch_capability else ""
        return f"bf16 {'native' if self.native else 'NOT native, emulated'} ({where}{cap})"


def cpu_flags(path: str = "/proc/cpuinfo") -> frozenset[str]:
    """The flags of the first CPU listed in ``path`` (empty when it cannot be read)."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith("flags"):
                    return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def cpu_model(path: str = "/proc/cpuinfo") -> str:
    """The CPU's model name (/proc/cpuinfo), else what ``platform`` knows: benchmarks print it."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine() or "unknown CPU"


def torch_capability() -> str | None:
    try:
        import torch

        return str(torch.backends.cpu.get_cpu_capability())
    except (ImportError, AttributeError):
        return None


@functools.lru_cache(maxsize=1)
def bf16_support() -> Bf16Support:
    """What this machine offers (cached: the CPU does not change under a running process).

    Native = the CPU reports AMX-BF16 or AVX512-BF16 AND torch dispatches AVX512-or-better
    kernels (a torch build or environment, e.g. ATEN_CPU_CAPABILITY=avx2, that does not use
    them would emulate bf16 all the same).
    """
    flags = tuple(f for f in NATIVE_FLAGS if f in cpu_flags())
    cap = torch_capability()
    torch_uses_them = cap is None or "AVX512" in cap.upper() or "AMX" in cap.upper()
    return Bf16Support(native=bool(flags) and torch_uses_them, flags=flags, torch_capability=cap)


def resolve_bf16(requested: bool) -> bool:
    """Whether to run bf16: ``requested`` and native. Warns (Bf16FallbackWarning) when refused."""
    if not requested:
        return False
    support = bf16_support()
    if support.native:
        return True
    warnings.warn(f"bf16=true ignored: this CPU has {support.describe()}, where bf16 runs slower than "
                  "float32; training runs in float32", Bf16FallbackWarning, stacklevel=2)
    return False


DEFAULT_THREADS = 1
"""One torch thread: on a shared 2-core machine a second thread made updates several times slower
(docs/BENCHMARK_TRAIN.md); pass --threads 2 on an idle machine."""


def set_threads(threads: int | None) -> None:
    """torch's intra-op threads: ``threads``, or ``DEFAULT_THREADS`` for None."""
    import torch

    if threads is not None and threads < 1:
        raise ValueError(f"--threads: must be >= 1, got {threads}")
    torch.set_num_threads(threads or DEFAULT_THREADS)
