"""Small helpers shared by the algorithms."""

from collections.abc import Iterable

import torch as th


def soft_update(params: Iterable[th.Tensor], target_params: Iterable[th.Tensor], tau: float) -> None:
    """
    Polyak update ``target = (1 - tau) * target + tau * param``, as SB3's ``polyak_update`` but in one fused
    ``foreach`` call over all tensors (agent-batched networks have few, large tensors: the per-tensor loop is
    mostly Python overhead).

    :param params: the online parameters
    :param target_params: the target parameters, in the same order
    :param tau: the soft update coefficient (between 0 and 1)
    """
    params, target_params = list(params), list(target_params)
    if len(params) != len(target_params):
        raise ValueError(f"{len(params)} parameters but {len(target_params)} target parameters.")
    with th.no_grad():
        th._foreach_lerp_(target_params, params, tau)
