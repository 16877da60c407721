"""
What :class:`~sb3_marl.common.vec_env.MultiAgentVecEnv` does around its env copies' steps, each in its own place, as
SB3 keeps them in wrappers: the episode monitor (SB3's ``VecMonitor``: the ``episode`` info and the monitor file)
and the non-finite check (SB3's ``VecCheckNan`` with ``raise_exception``: the first NaN or infinity is an error),
for (copy, agent) slots. Not wrappers themselves: the VecEnv resets each copy inside its step, so it calls them per
copy, as its episodes end.
"""

import os
import time
from collections.abc import Sequence
from typing import Any, NoReturn

import numpy as np
from stable_baselines3.common.monitor import ResultsWriter


class EpisodeMonitor:
    """
    Each env copy's running episode: the agents' returns and the length; at its end, SB3's ``Monitor``-style
    ``episode`` info and, with a monitor file, one row of it (``r``, ``l``, ``t`` and a ``r_<agent>`` column per
    agent), so SB3's ``load_results`` and rl-zoo's ``plot_train`` read it.

    :param agents: the agents' names
    :param n_copies: env copies
    :param agent_reduction: how the episode return ``r`` reduces the agents' returns, ``"sum"`` or ``"mean"``
    :param monitor_file: the CSV to write every finished episode to (None: none); ``".monitor.csv"`` is appended
        unless present
    :param keep_rows: continue an existing monitor file: keep its first ``keep_rows`` episodes, drop any later ones,
        and append (None: a new file)
    :param env_id: the env's name, for the file's header
    """

    #: what a snapshot of the monitor holds (:meth:`snapshot`)
    SNAPSHOT_FIELDS = ("returns", "lengths", "rows", "agent_reduction")

    def __init__(
        self,
        agents: Sequence[str],
        n_copies: int,
        agent_reduction: str,
        monitor_file: str | None = None,
        keep_rows: int | None = None,
        env_id: str = "",
    ):
        self.agents, self.agent_reduction = tuple(agents), agent_reduction
        #: the running episode's return of each agent, and its length, per copy
        self.returns = np.zeros((n_copies, len(self.agents)), dtype=np.float64)
        self.lengths = np.zeros(n_copies, dtype=np.int64)
        self.t_start = time.time()
        #: episodes written to the monitor file
        self.rows = 0
        self._writer: ResultsWriter | None = None
        if monitor_file is not None:
            if keep_rows is not None:
                self.rows = _truncate_monitor(monitor_file, keep_rows)
            self._writer = ResultsWriter(
                monitor_file,
                header={"t_start": self.t_start, "env_id": env_id},
                extra_keys=tuple(f"r_{agent}" for agent in self.agents),
                override_existing=keep_rows is None,
            )

    def step(self, copy: int, rewards: np.ndarray) -> None:
        """
        :param copy: the env copy
        :param rewards: its agents' rewards of the step, (n_agents,)
        """
        self.returns[copy] += rewards
        self.lengths[copy] += 1

    def end_episode(self, copy: int) -> dict[str, Any]:
        """
        Close the copy's episode: write its row and start counting the next one.

        :param copy: the env copy
        :return: ``{"r": the reduced return, "l": length, "t": seconds since the monitor started, "agent_returns":
            {agent: return}}``
        """
        returns = self.returns[copy]
        episode: dict[str, Any] = {
            "r": float(getattr(returns, self.agent_reduction)()),
            "l": int(self.lengths[copy]),
            "t": round(time.time() - self.t_start, 6),
            "agent_returns": {agent: float(returns[a]) for a, agent in enumerate(self.agents)},
        }
        if self._writer is not None:
            agent_columns = {f"r_{agent}": value for agent, value in episode["agent_returns"].items()}
            self._writer.write_row({"r": episode["r"], "l": episode["l"], "t": episode["t"], **agent_columns})
            self.rows += 1
        self.reset(copy)
        return episode

    def reset(self, copy: int) -> None:
        """Start the copy's episode afresh (its counts so far are dropped, as at a reset)."""
        self.returns[copy] = 0.0
        self.lengths[copy] = 0

    def snapshot(self) -> dict[str, Any]:
        """The running episodes and the rows written, and the seconds elapsed, for a checkpoint."""
        return {**{name: getattr(self, name) for name in self.SNAPSHOT_FIELDS}, "elapsed": time.time() - self.t_start}

    def restore_snapshot(self, snapshot: dict[str, Any]) -> None:
        """Continue from :meth:`snapshot`: the episode times go on from the saved run's; the file is this one's."""
        for name in self.SNAPSHOT_FIELDS:
            setattr(self, name, snapshot[name])
        self.t_start = time.time() - snapshot["elapsed"]

    def close(self) -> None:
        """Close the monitor file (if any)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None


class FiniteCheck:
    """
    Stop with a ``ValueError`` at the first NaN or infinity that an env copy returns (an observation, a global state,
    a reward) or that is sent to it (an action), naming the copy, the agent, the step and the field.

    :param agents: the agents' names
    """

    def __init__(self, agents: Sequence[str]):
        self.agents = tuple(agents)

    def check_actions(self, actions: np.ndarray, episode_steps: np.ndarray, vec_step: int) -> None:
        """
        :param actions: (n_copies, n_agents, act_dim)
        :param episode_steps: each copy's steps in its episode so far
        :param vec_step: the VecEnv's steps so far
        """
        if np.isfinite(actions).all():
            return
        copy, agent = (int(i) for i in np.argwhere(~np.isfinite(actions))[0][:2])
        raise ValueError(
            f"Env copy {copy}, agent {self.agents[agent]!r}, step {episode_steps[copy] + 1} of its episode "
            f"(step {vec_step + 1} of this VecEnv): the action sent to the env is not finite. A policy that "
            "outputs NaN has diverged (see the losses; a lower learning rate usually helps)."
        )

    def check_returns(
        self,
        copy: int,
        observations: np.ndarray,
        state: np.ndarray,
        rewards: np.ndarray | None,
        episode_step: int | None,
        vec_step: int,
    ) -> None:
        """
        :param copy: the env copy
        :param observations: its agents' observations, (n_agents, obs_dim)
        :param state: its global state
        :param rewards: its agents' rewards of the step (None at a reset)
        :param episode_step: the step of its episode (None: at a reset)
        :param vec_step: the VecEnv's steps so far
        """
        for field, values in {"observation": observations, "reward": rewards}.items():
            if values is not None and not np.isfinite(values).all():
                agent = int(np.argwhere(~np.isfinite(values))[0][0])
                self._raise(copy, f"{field} for agent {self.agents[agent]!r}", values[agent], episode_step, vec_step)
        if not np.isfinite(state).all():
            self._raise(copy, "global state", state, episode_step, vec_step)

    @staticmethod
    def _raise(copy: int, field: str, values: np.ndarray, episode_step: int | None, vec_step: int) -> NoReturn:
        step = "at reset" if episode_step is None else f"at step {episode_step} of its episode"
        raise ValueError(
            f"Env copy {copy} returned a non-finite {field} {step} (step {vec_step + 1} of this VecEnv): "
            f"{values}. The env is at fault; make_vec_env(..., check_finite=False) turns this check off."
        )


def _truncate_monitor(monitor_file: str, rows: int) -> int:
    """
    Keep the comment line, the column header and the first ``rows`` episodes of a monitor file.

    :param monitor_file: the file (``monitor.csv`` is appended as ``ResultsWriter`` does)
    :param rows: how many episodes to keep
    :return: the number kept
    """
    path = monitor_file if monitor_file.endswith("monitor.csv") else monitor_file + ".monitor.csv"
    if not os.path.isfile(path):
        raise FileNotFoundError(f"There is no monitor file {path} to continue.")
    with open(path, newline="\n") as file:
        lines = file.readlines()
    if len(lines) < 2 + rows:
        raise ValueError(f"{path} holds {len(lines) - 2} episodes, fewer than the {rows} the checkpoint has written.")
    with open(path, "w", newline="\n") as file:
        file.writelines(lines[: 2 + rows])
    return rows
