"""What runs where on this machine: ``device=auto`` and ``agent.hidden_matmul_dtype=auto``
resolved, as training, evaluation and the benchmark resolve them."""

from __future__ import annotations

import torch


def resolve_device(device: str) -> str:
    """``device`` as torch takes it: ``auto`` is ``cuda`` where CUDA is present, else ``cpu``."""
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


def resolve_hidden_matmul_dtype(dtype: str, device: str | torch.device) -> str:
    """``agent.hidden_matmul_dtype`` as it runs on ``device``: ``auto`` is bfloat16 on a CPU
    with bfloat16 instructions (``cpu_has_bfloat16``), float32 elsewhere, CUDA included."""
    if dtype != "auto":
        return dtype
    return "bfloat16" if torch.device(device).type == "cpu" and cpu_has_bfloat16() else "float32"


def cpu_has_bfloat16() -> bool:
    """Whether this CPU has bfloat16 instructions, AVX512-BF16 or AMX (oneDNN's own check,
    ``torch.ops.mkldnn._is_mkldnn_bf16_supported``, also says yes to plain AVX-512, which
    only emulates bfloat16)."""
    return torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported()
