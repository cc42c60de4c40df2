"""The authors' published data.

The initial weights the project ships, and the Wiener increments of the published script,
regenerated with PyTorch where it is importable.
"""

from __future__ import annotations

import numpy as np

from lylatherm_env import _core

#: Loop steps of the published script (``s = 1 .. 5999``; ``docs/model.md`` section 2, item 2).
PUBLISHED_STEPS = 5999

#: Parameter count of the paper's network.
PUBLISHED_PARAMETERS = 995

#: Step of the published script (s).
PUBLISHED_DT = 0.005


def _published_config() -> _core.Config:
    return _core.resolve_config("published-code")


def published_initial_weights(layout: str = "canonical") -> np.ndarray:
    """The published initial weights.

    The published initial weights (PyTorch Kaiming-normal, seed 0; ``docs/model.md`` section 2,
    item 9), from the copy the engine ships.

    Args:
        layout: ``"canonical"`` (the engine's ``[vec(V1); ...]``) or ``"torch"`` (per layer the
            weight matrix row-major, then the bias vector, as the file stores it).

    Returns:
        The weights, shape ``(995,)``, in ``layout``.
    """
    torch_order = _core.published_initial_weights_torch()
    if layout == "torch":
        return torch_order
    if layout == "canonical":
        return _core.torch_to_canonical(torch_order, _published_config())
    raise _core.UnknownNameError(f"unknown layout {layout!r}: allowed 'canonical', 'torch'")


def torch_available() -> bool:
    """Whether PyTorch is installed.

    Whether PyTorch is installed (needed only for :func:`published_increments`). It is looked
    up, not imported: importing torch takes seconds, in C code that a Ctrl-C cannot stop.
    """
    import importlib.util

    return importlib.util.find_spec("torch") is not None


def published_increments(
    steps: int = PUBLISHED_STEPS,
    parameters: int = PUBLISHED_PARAMETERS,
    dt: float = PUBLISHED_DT,
    layout: str = "canonical",
) -> np.ndarray:
    """The published script's Wiener increments.

    The published script's Wiener increments, ``steps x parameters`` (``docs/model.md``
    section 2, item 10).

    After ``torch.manual_seed(0)``, one ``torch.randn(p) * sqrt(dt)`` (float32) per loop step,
    returned as float64. The script adds each draw to its flat PyTorch-ordered parameter
    vector, so by default every row is permuted into the engine's canonical layout (the order
    ``simulate(..., increments=...)`` takes); ``layout="torch"`` returns the draws as drawn.
    Requires PyTorch (``pip install lylatherm_env[torch]``).

    Raises:
        ImportError: PyTorch is not importable.
        UnknownNameError: ``layout`` is not ``"canonical"`` or ``"torch"``.
    """
    if layout not in ("canonical", "torch"):
        raise _core.UnknownNameError(f"unknown layout {layout!r}: allowed 'canonical', 'torch'")
    import torch

    generator = torch.Generator().manual_seed(0)
    scale = float(np.sqrt(dt))
    rows = [
        (torch.randn(parameters, generator=generator, dtype=torch.float32) * scale).numpy()
        for _ in range(steps)
    ]
    draws = np.asarray(rows, dtype=np.float64)
    if layout == "torch":
        return draws
    # canonical[i] = torch[order[i]]: the layout map applied to the indices themselves.
    indices = np.arange(parameters, dtype=np.float64)
    order = _core.torch_to_canonical(indices, _published_config()).astype(np.intp)
    return np.ascontiguousarray(draws[:, order])
