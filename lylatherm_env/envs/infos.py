"""Gymnasium's vector form of ``info``: per-sub-environment columns with ``_key`` masks, and back.

``batched_info`` turns the task's info of a batch (a dict of columns) into the vector form;
``info_of`` turns the vector form back into one sub-environment's own dict, the dict a single
environment returns (what ``final_info`` and the stable-baselines3 adapter need).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def batched_info(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """A dict of per-sub-environment columns in Gymnasium's vector form.

    ``info[key][i]`` with the mask ``info["_" + key]``; entries outside ``mask`` are zero
    (None for objects).
    """
    out: dict[str, Any] = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = batched_info(value, mask)
        else:
            column = np.asarray(value)
            blank: Any = None if column.dtype == object else np.zeros((), column.dtype)
            out[key] = np.where(mask, column, blank)
        out["_" + key] = mask.copy()
    return out


def info_of(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Sub-environment ``i``'s own dict from a vector-form info.

    Sub-environment ``i``'s own dict from a vector-form info (what a single env returns):
    the keys whose mask holds at ``i``, with plain Python values.
    """
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get("_" + key)
        if mask is None or not mask[i]:
            continue
        if isinstance(value, dict):
            out[key] = info_of(value, i)
        else:
            item = value[i]
            out[key] = item.item() if isinstance(item, np.generic) else item
    return out


def vector_info(info: dict[str, Any], shown: np.ndarray, diverged: np.ndarray) -> dict[str, Any]:
    """The task's step info in vector form.

    Args:
        info: The task's info of a batch step (its ``divergence`` entry's reasons made an array).
        shown: The sub-environments whose info the step shows.
        diverged: The sub-environments that diverged in the step.

    Returns:
        Every key masked by ``shown``, ``divergence`` by ``shown & diverged`` only.
    """
    divergence = info.pop("divergence", None)
    out = batched_info(info, shown) if shown.any() else {}
    if divergence is not None:
        divergence["reason"] = np.array(divergence["reason"], dtype=object)
        if (shown & diverged).any():
            out["divergence"] = batched_info(divergence, shown & diverged)
            out["_divergence"] = shown & diverged
        info["divergence"] = divergence
    return out
