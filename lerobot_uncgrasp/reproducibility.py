"""The same episodes on every x86-64 CPU: torch's CPU kernels, pinned, and what an evaluation records.

torch and its oneDNN convolutions pick their kernels by the CPU's instruction set (AVX2, AVX-512). The kernels
round differently, a learned policy's near-equal Q values then rank differently, and its episodes part ways: the
same checkpoint scored 58.2 % of grasps on an AVX-512 machine and 55.4 % on an AVX2 one, on the same 60 scenes
(docs/results/cpu_kernels). Capped at AVX2, the AVX-512 machine repeats the AVX2 machine's episodes exactly.

`pin_cpu_kernels` caps both at AVX2, which every x86-64 CPU of the last decade has, where the caller has not set
the two variables itself; `UNCGRASP_CPU_KERNELS=native` leaves the machine's own (see
benchmarks/bench_cpu_kernels.py for what they cost). torch reads the variables when it first runs a kernel of each
kind, so this must run before the first forward pass; importing `lerobot_uncgrasp` (which LeRobot's plugin
discovery does) runs it.
"""

from __future__ import annotations

import os
import platform

# The kernel caps: oneDNN (convolutions) and ATen (elementwise and reductions).
CPU_KERNEL_CAPS = {"ONEDNN_MAX_CPU_ISA": "AVX2", "ATEN_CPU_CAPABILITY": "avx2"}
CPU_KERNELS_ENV = "UNCGRASP_CPU_KERNELS"  # "avx2" (the default) or "native"
X86_64 = ("x86_64", "AMD64")


def pin_cpu_kernels() -> None:
    """Cap torch's CPU kernels at AVX2 on x86-64, where the caller has not chosen them (see the module)."""
    choice = os.environ.get(CPU_KERNELS_ENV, "avx2")
    if choice not in ("avx2", "native"):
        raise ValueError(f"{CPU_KERNELS_ENV} must be 'avx2' or 'native', got {choice!r}")
    if choice == "avx2" and platform.machine() in X86_64:
        for name, value in CPU_KERNEL_CAPS.items():
            os.environ.setdefault(name, value)


def software_environment() -> dict:
    """What a learned policy's episodes depend on besides the code and the scenes: the versions, and the CPU
    kernels in effect. An evaluation pairs only with evaluations made under the same."""
    import mujoco
    import numpy as np
    import torch

    return {
        "torch": torch.__version__,
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "onednn_max_cpu_isa": os.environ.get("ONEDNN_MAX_CPU_ISA", "ALL"),
    }
