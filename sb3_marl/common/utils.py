"""Small helpers shared by the algorithms."""

import platform
from collections.abc import Iterable

import torch as th
from torch import nn

from sb3_marl.common.torch_layers import agent_parameters


def soft_update(params: Iterable[th.Tensor], target_params: Iterable[th.Tensor], tau: float | th.Tensor) -> None:
    """
    Polyak update ``target = (1 - tau) * target + tau * param``, as SB3's ``polyak_update`` but in one fused
    ``foreach`` call over all tensors (agent-batched networks have few, large tensors: the per-tensor loop is
    mostly Python overhead).

    :param params: the online parameters
    :param target_params: the target parameters, in the same order
    :param tau: the soft update coefficient (between 0 and 1), or a 0-d tensor of it (computed on the device)
    """
    params, target_params = list(params), list(target_params)
    if len(params) != len(target_params):
        raise ValueError(f"{len(params)} parameters but {len(target_params)} target parameters.")
    with th.no_grad():
        if isinstance(tau, th.Tensor):
            th._foreach_lerp_(target_params, params, [tau] * len(params))
        else:
            th._foreach_lerp_(target_params, params, tau)


#: torch.nn's modules whose forward computes the same in training and evaluation mode: those of these files, less the
#: classes below (RReLU samples its slope in training; MultiheadAttention has dropout)
_MODE_FREE_TORCH_FILES = frozenset(
    f"torch.nn.modules.{name}"
    for name in ("activation", "linear", "flatten", "container", "sparse", "normalization", "conv", "pooling", "padding")
)
_MODE_DEPENDENT_TORCH_CLASSES = (nn.RReLU, nn.MultiheadAttention)


def reads_training_mode(module: nn.Module) -> bool:
    """
    Whether ``module``'s own forward may compute differently in training and in evaluation mode.

    A module says so itself with a ``reads_training_mode`` attribute (this package's layers: only attention with
    dropout does); this package's other layers, and torch's layers known to ignore the mode (linear layers,
    activations, LayerNorm, containers), do not. Anything else does, as far as this can tell: dropout, batch norm,
    recurrent layers, a user's own module.

    :param module: one module (its children are judged separately)
    """
    declared = getattr(module, "reads_training_mode", None)
    if declared is not None:
        return bool(declared)
    cls = type(module)
    if cls.__module__.startswith("sb3_marl."):
        return False
    return cls.__module__ not in _MODE_FREE_TORCH_FILES or isinstance(module, _MODE_DEPENDENT_TORCH_CLASSES)


def mode_dependent_modules(*networks: nn.Module) -> list[nn.Module]:
    """
    The modules of ``networks`` (themselves included) that :func:`reads_training_mode`: the only ones whose mode
    ``set_training_mode`` needs to switch.

    :param networks: the networks to search
    """
    return [module for network in networks for module in network.modules() if reads_training_mode(module)]


class AgentGradClipper:
    """
    Clips the gradients of an agent-batched network to a norm per agent, as ``th.nn.utils.clip_grad_norm_`` clips
    one network's: each agent's slice of every agent-batched parameter (one slice per agent, per critic of an agent,
    or per sharing group) is scaled by ``min(1, max_norm / (norm + 1e-6))``, its norm taken over all of that
    agent's slices. The parameters outside the agent-batched layers (FACMAC's mixer) are clipped together, as one
    more unit. Batched over the agents: the slices are gathered into one (agents, entries) tensor for the norms and
    scaled in one ``foreach`` call, no operation per agent.

    :param network: the network whose gradients to clip (its parameters are read once, here)
    :param max_norm: the largest norm of an agent's gradient
    """

    def __init__(self, network: nn.Module, max_norm: float):
        if not max_norm > 0:
            raise ValueError(f"max_norm must be positive, got {max_norm}.")
        self.max_norm = max_norm
        batched, self.other = agent_parameters(network)
        sizes = {param.shape[dim] for param, dim in batched}
        if len(sizes) > 1:
            name = type(network).__name__
            raise ValueError(f"{name}'s agent-batched parameters hold {sorted(sizes)} agents, not one number.")
        self.n_groups = sizes.pop() if sizes else 0
        self.batched = batched
        # the shape that broadcasts the per-agent scale over each parameter
        self.views = [tuple(-1 if d == dim else 1 for d in range(param.dim())) for param, dim in batched]

    def __call__(self) -> th.Tensor:
        """
        Clip the gradients in place.

        :return: the norms before clipping, (n_groups,) for the agents' slices, then one for the other parameters
            if there are any
        """
        norms = []
        with th.no_grad():
            present = [
                (param.grad, dim, view)
                for (param, dim), view in zip(self.batched, self.views, strict=True)
                if param.grad is not None
            ]
            if present:
                # (n_groups, entries): each agent's slices side by side (a copy only where agents are not dim 0)
                rows = [grad.movedim(dim, 0).reshape(self.n_groups, -1) for grad, dim, _ in present]
                norm = th.linalg.vector_norm(th.cat(rows, dim=1), dim=1)
                scale = (self.max_norm / (norm + 1e-6)).clamp(max=1.0)
                scales = {view: scale.view(view) for view in set(self.views)}
                th._foreach_mul_([grad for grad, _, _ in present], [scales[view] for _, _, view in present])
                norms.append(norm)
            others = [param for param in self.other if param.grad is not None]
            if others:
                norms.append(th.nn.utils.clip_grad_norm_(others, self.max_norm, foreach=True).view(1))
        return th.cat(norms) if norms else th.zeros(0)


def bf16_is_native(device: th.device) -> bool:
    """
    Whether ``device`` computes bfloat16 matrix products in hardware: a CUDA GPU with bfloat16 units (Ampere or
    later), or a CPU with AVX512-BF16, AMX or Arm's BF16 instructions. Elsewhere PyTorch emulates them, many times
    slower than fp32 (on an AVX2 CPU, a batched bfloat16 product falls back to one small ``addmm`` per batch entry).

    :param device: the model's device
    :return: True where bfloat16 products run natively
    """
    if device.type == "cuda":
        return th.cuda.is_bf16_supported(including_emulation=False)
    if device.type != "cpu":
        return False
    if th.cpu._is_avx512_bf16_supported() or th.cpu._is_amx_tile_supported():
        return True
    return platform.machine().lower() in ("arm64", "aarch64") and th.ops.mkldnn._is_mkldnn_bf16_supported()
