"""Parameter sharing: the groups of agents that share a network, and a group's agents stacked along the batch."""

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch as th
from torch import nn

#: the settings of ``share_parameters``: which networks the agents of a group share
SHARE_PARAMETERS = ("none", "actors", "critics", "all")


def default_group(agent: str) -> str:
    """An agent's group by name: the prefix before a last ``_<number>`` (``adversary_0`` -> ``adversary``), else the name."""
    match = re.fullmatch(r"(.+)_\d+", agent)
    return match.group(1) if match else agent


@dataclass(frozen=True)
class AgentGroups:
    """
    Which agents share one network: ``group_of[a]`` is agent a's group, ``position[a]`` its place in the group
    (groups in order of their first agent, agents in their env order).

    :param names: the groups' names
    :param group_of: each agent's group index
    :param position: each agent's index within its group
    """

    names: tuple[str, ...]
    group_of: tuple[int, ...]
    position: tuple[int, ...]

    @classmethod
    def from_agents(cls, agents: Sequence[str], agent_groups: Mapping[str, Sequence[str]] | None = None) -> "AgentGroups":
        """
        :param agents: the agents' names, in env order
        :param agent_groups: ``{group: [agent, ...]}`` covering every agent once; None: by name (:func:`default_group`)
        :return: the groups
        """
        if agent_groups is None:
            key = {agent: default_group(agent) for agent in agents}
        else:
            key = {agent: group for group, members in agent_groups.items() for agent in members}
            listed = [agent for members in agent_groups.values() for agent in members]
            unknown = sorted(set(listed) - set(agents))
            repeated = sorted({agent for agent in listed if listed.count(agent) > 1})
            missing = [agent for agent in agents if agent not in key]
            if unknown or repeated or missing:
                raise ValueError(
                    f"agent_groups must name every agent of {list(agents)} exactly once: unknown {unknown}, listed more "
                    f"than once {repeated}, missing {missing}."
                )
        names = tuple(dict.fromkeys(key[agent] for agent in agents))
        group_of = tuple(names.index(key[agent]) for agent in agents)
        position = tuple(group_of[:a].count(group_of[a]) for a in range(len(agents)))
        return cls(names, group_of, position)

    @classmethod
    def separate(cls, n_agents: int) -> "AgentGroups":
        """Every agent its own network (no sharing)."""
        return cls(tuple(str(a) for a in range(n_agents)), tuple(range(n_agents)), (0,) * n_agents)

    @property
    def n_groups(self) -> int:
        return len(self.names)

    @property
    def size(self) -> int:
        """The largest group's number of agents (smaller groups are padded to it when stacked)."""
        return max(self.position) + 1

    @property
    def shared(self) -> bool:
        """Whether some agents share a network."""
        return self.size > 1


class AgentGrouping(nn.Module):
    """
    Stacks the agents of each group along the batch, so that a group's shared network is one matrix product:
    ``(replicas * n_agents, batch, ...) -> (replicas * n_groups, size * batch, ...)`` and back (``replicas``: the
    critics per agent, each with its own weights). Without sharing both are the identity; with groups that are
    contiguous runs of one size, views; otherwise one gather each, smaller groups padded with zero rows.

    :param groups: the groups
    :param replicas: how many networks each agent has (``n_critics``)
    :param agent_id: append each agent's one-hot position in its group to the inputs (:meth:`with_id`)
    """

    gather_index: th.Tensor
    scatter_index: th.Tensor
    ids: th.Tensor

    def __init__(self, groups: AgentGroups, replicas: int = 1, agent_id: bool = False):
        super().__init__()
        self.groups, self.replicas = groups, replicas
        self.n_agents, self.size = len(groups.group_of), groups.size
        self.id_dim = self.size if agent_id else 0
        n_groups, size = groups.n_groups, self.size
        slots = [groups.group_of[a] * size + groups.position[a] for a in range(self.n_agents)]
        self.identity = not groups.shared
        self.view_only = slots == list(range(self.n_agents)) and n_groups * size == self.n_agents
        # slot (r, g, p) <- row (r, a) of the input; padding slots read the zero row appended at the end
        gather = th.full((replicas, n_groups * size), replicas * self.n_agents, dtype=th.long)
        scatter = th.empty(replicas, self.n_agents, dtype=th.long)
        for r in range(replicas):
            for a, slot in enumerate(slots):
                gather[r, slot] = r * self.n_agents + a
                scatter[r, a] = r * n_groups * size + slot
        self.register_buffer("gather_index", gather.view(-1), persistent=False)
        self.register_buffer("scatter_index", scatter.view(-1), persistent=False)
        ids = th.zeros(self.n_agents, 1, self.id_dim)
        if agent_id:
            ids[th.arange(self.n_agents), 0, th.as_tensor(groups.position)] = 1.0
        self.register_buffer("ids", ids, persistent=False)

    def with_id(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: (m * n_agents, batch, ..., features), agent-major within each of the m blocks
        :return: (m * n_agents, batch, ..., features + id_dim), each agent's one-hot position appended (if ``agent_id``)
        """
        if not self.id_dim:
            return x
        ids = self.ids.repeat(x.shape[0] // self.n_agents, 1, 1)
        ids = ids.view(x.shape[0], 1, *([1] * (x.dim() - 3)), self.id_dim).expand(*x.shape[:-1], self.id_dim)
        return th.cat([x, ids], dim=-1)

    def stack(self, x: th.Tensor) -> th.Tensor:
        """:param x: (replicas * n_agents, batch, ...); :return: (replicas * n_groups, size * batch, ...)"""
        if self.identity:
            return x
        rows, batch, rest = x.shape[0], x.shape[1], x.shape[2:]
        n_groups = self.groups.n_groups
        if self.view_only:
            return x.reshape(rows // self.size, self.size * batch, *rest)
        padded = th.cat([x, x.new_zeros(1, batch, *rest)])
        return padded[self.gather_index].view(self.replicas * n_groups, self.size * batch, *rest)

    def unstack(self, y: th.Tensor) -> th.Tensor:
        """:param y: (replicas * n_groups, size * batch, ...); :return: (replicas * n_agents, batch, ...)"""
        if self.identity:
            return y
        batch = y.shape[1] // self.size
        rest = y.shape[2:]
        slots = y.reshape(y.shape[0] * self.size, batch, *rest)
        return slots if self.view_only else slots[self.scatter_index]
