"""The base of the multi-agent off-policy algorithms: SB3's ``OffPolicyAlgorithm`` over a multi-agent VecEnv."""

import warnings
from copy import deepcopy
from typing import Any, TypeVar, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
from stable_baselines3.common.noise import ActionNoise, VectorizedActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_pkl
from stable_baselines3.common.type_aliases import (
    GymEnv,
    MaybeCallback,
    RolloutReturn,
    Schedule,
    TrainFreq,
    TrainFrequencyUnit,
)
from stable_baselines3.common.utils import (
    FloatSchedule,
    safe_mean,
    should_collect_more_steps,
    update_learning_rate,
)
from stable_baselines3.common.vec_env import VecEnv, unwrap_vec_normalize

from sb3_marl.common import checkpoint
from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.buffers import MultiAgentReplayBuffer, SequenceReplayBuffer
from sb3_marl.common.callbacks import EnvStepProgressBarCallback, check_eval_callbacks
from sb3_marl.common.distributions import sample_choices
from sb3_marl.common.env_util import make_vec_env, to_multiagent_vec_env
from sb3_marl.common.exploration import check_exploration, exploration_now
from sb3_marl.common.policies import AgentActor, AgentNetwork, MultiAgentPolicy
from sb3_marl.common.precision import check_precision, resolve_precision
from sb3_marl.common.sequence import SequencePolicy, sequence_policy_names
from sb3_marl.common.sequence.saved import saved_policy_objects
from sb3_marl.common.vec_env import MultiAgentVecEnv
from sb3_marl.common.vec_normalize import MultiAgentVecNormalize

SelfMultiAgentOffPolicyAlgorithm = TypeVar("SelfMultiAgentOffPolicyAlgorithm", bound="MultiAgentOffPolicyAlgorithm")


class MultiAgentOffPolicyAlgorithm(OffPolicyAlgorithm):
    """
    The base of multi-agent off-policy algorithms with deterministic actors (MADDPG and its family): the env,
    exploration, rollouts into the joint replay buffer, and what is saved. The update is the algorithm's
    (:class:`~sb3_marl.MATD3` holds the family's; the others are special cases of it).

    The env is a PettingZoo ``ParallelEnv`` (or a factory of one, or a SuperSuit vec env of one), seen as a
    :class:`~sb3_marl.common.vec_env.MultiAgentVecEnv` with a slot per (env copy, agent). A timestep is one
    step of one env copy (all agents act once), so ``learn(2_000_000)`` means 2M environment steps.

    :param policy: the policy model to use ("MlpPolicy", ...)
    :param env: the env to learn from: a PettingZoo ``ParallelEnv``, a factory of one, a SuperSuit vec env of one,
        a :class:`~sb3_marl.common.vec_env.MultiAgentVecEnv`, or a registered name for
        :func:`~sb3_marl.common.env_util.make_vec_env` (a scenario such as ``"spread-6a"``, or an mpe2 id such as
        ``"simple_spread_v4"``); None when loading
    :param learning_rate: actor learning rate, a float or a schedule of the progress remaining (1 to 0)
    :param critic_learning_rate: critic learning rate, a float or a schedule
    :param buffer_size: size of the replay buffer, in joint transitions
    :param learning_starts: how many env steps of uniformly random actions to collect before learning starts
    :param batch_size: minibatch size of each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor
    :param n_steps: the length of the n-step returns the critics learn from (1: one-step TD, the paper's); SB3's
        ``n_steps``: the replay buffer sums up to ``n_steps`` discounted rewards of an episode and bootstraps from
        the last step's next observation (also ``replay_buffer_kwargs=dict(n_steps=..., gamma=...)``)
    :param train_freq: update the model every ``train_freq`` steps (of all env copies), or ``(n, "episode")``
    :param gradient_steps: gradient steps after each rollout (-1: as many as env steps collected)
    :param epsilon: probability that an agent takes a uniformly random action instead of its policy's (per agent
        and step, after ``learning_starts``): a float, or a schedule of the progress remaining (1 to 0) as the
        learning rates take (see :func:`exploration_decay`)
    :param noise_rate: standard deviation of the Gaussian noise added to the policy's actions, in units of half
        the action range (the paper's code base: ``noise_rate * high_action`` for actions in [-high, high]); a
        float or a schedule, as ``epsilon``. Not used for discrete actions, whose exploration samples the actors'
        categoricals (plus ``epsilon``)
    :param action_noise: an SB3 ``ActionNoise`` added on top, in the scaled action space (one value per slot); Box
        actions only
    :param replay_buffer_class: replay buffer class (a :class:`MultiAgentReplayBuffer` subclass)
    :param replay_buffer_kwargs: keyword arguments for the replay buffer
    :param policy_kwargs: extra arguments of the policy (``net_arch``, ``activation_fn``, ...)
    :param stats_window_size: number of episodes that the rollout statistics average over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param verbose: 0 no output, 1 info, 2 debug
    :param device: PyTorch device
    :param seed: seed of the pseudo random generators (and of the env copies, ``seed + copy``)
    :param seq_len: window length of sequence policies (``common/sequence/``: "LstmPolicy", "GruPolicy",
        "AttentionPolicy", "TransformerPolicy"; default 5); not used by "MlpPolicy"
    :param precision: ``"fp32"``; ``"bf16"``: the update's matrix products in bfloat16 (autocast, on CPU and CUDA)
        in the networks where that pays, on hardware that computes bfloat16 natively (see ``bf16_networks``):
        the critics that read at least ``BF16_MIN_CRITIC_INPUT`` (400) input features, as the joint critics do at 9
        agents, and the LSTM actor at ``seq_len`` 20 or more; elsewhere fp32. Or a dict naming each network's, e.g.
        ``{"actor": "bf16", "critic": "fp32"}`` (a network not named: fp32), which applies as given. Weights,
        optimizer state, losses and network outputs stay fp32, and so does acting
    :param _init_setup_model: whether to build the networks at creation
    """

    policy: MultiAgentPolicy
    policy_class: type[MultiAgentPolicy]
    replay_buffer: MultiAgentReplayBuffer
    env: MultiAgentVecEnv | MultiAgentVecNormalize
    action_space: spaces.Box | spaces.Discrete | spaces.MultiDiscrete  # checked by SB3 (supported_action_spaces)
    #: the multi-agent VecEnv's observations are one array (SB3 also allows dicts)
    _last_obs: np.ndarray | None
    #: aliases of the policy's networks
    actor: AgentActor
    actor_target: AgentActor
    critic: AgentNetwork
    critic_target: AgentNetwork
    #: the model's own random generator (exploration and replay sampling), seeded by ``seed``
    np_random: np.random.Generator

    def __init__(
        self,
        policy: str | type[BasePolicy],
        env: GymEnv | Any,
        learning_rate: float | Schedule = 1e-3,
        critic_learning_rate: float | Schedule = 1e-2,
        buffer_size: int = 500_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.01,
        gamma: float = 0.95,
        n_steps: int = 1,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        epsilon: float | Schedule = 0.1,
        noise_rate: float | Schedule = 0.1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[MultiAgentReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        device: th.device | str = "auto",
        seed: int | None = None,
        seq_len: int | None = None,
        precision: str | dict[str, str] = "fp32",
        _init_setup_model: bool = True,
    ):
        check_exploration("epsilon", epsilon, "a probability, in [0, 1]", lambda value: 0.0 <= value <= 1.0)
        check_exploration("noise_rate", noise_rate, "a standard deviation, >= 0", lambda value: value >= 0.0)
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size is the number of transitions per update: an integer >= 1, got {batch_size!r}.")
        if isinstance(buffer_size, bool) or not isinstance(buffer_size, int) or buffer_size < 1:
            raise ValueError(f"buffer_size is the number of joint transitions kept: an integer >= 1, got {buffer_size!r}.")
        if isinstance(env, str):
            env = make_vec_env(env)
        if replay_buffer_class is not None and not issubclass(replay_buffer_class, MultiAgentReplayBuffer):
            raise TypeError(
                f"replay_buffer_class must be a MultiAgentReplayBuffer subclass, got {replay_buffer_class.__name__}."
            )
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            support_multi_env=True,
            monitor_wrapper=False,
            seed=seed,
            sde_support=False,
            supported_action_spaces=(spaces.Box, spaces.Discrete, spaces.MultiDiscrete),
        )
        self.n_steps = n_steps
        if action_noise is not None and self.action_space is not None and not isinstance(self.action_space, spaces.Box):
            raise ValueError(
                f"action_noise is added to continuous actions; this env's are discrete ({self.action_space}), and "
                "their exploration samples the actors' categoricals (plus epsilon)."
            )
        self.critic_learning_rate = critic_learning_rate
        self.epsilon = epsilon
        self.noise_rate = noise_rate
        is_sequence = issubclass(self.policy_class, SequencePolicy)
        if seq_len is not None and (isinstance(seq_len, bool) or not isinstance(seq_len, int) or seq_len < 1):
            raise ValueError(f"seq_len is the window length of sequence policies: an integer >= 1, got {seq_len!r}.")
        if seq_len is not None and not is_sequence:
            raise ValueError(
                f"seq_len={seq_len} is for sequence policies ({', '.join(sequence_policy_names())}), but the policy is "
                f"{self.policy_class.__name__}, which reads the current step only."
            )
        if is_sequence and replay_buffer_class is not None and not issubclass(replay_buffer_class, SequenceReplayBuffer):
            raise TypeError(f"Sequence policies need a SequenceReplayBuffer, got {replay_buffer_class.__name__}.")
        self.seq_len = seq_len if seq_len is not None else (5 if is_sequence else None)
        check_precision(precision, self.device)
        self.precision = precision
        # The global state of each copy before the next step, (n_copies, state_dim), beside SB3's `_last_obs`.
        self._last_state: np.ndarray | None = None
        # The rolling windows of sequence policies during training (None for MLP policies).
        self._policy_state: tuple[np.ndarray, ...] | None = None
        # Read off the env; a loaded model overwrites it with the saved one and `_setup_model` compares the two.
        self.agent_layout: AgentLayout | None = self.env.layout if self.env is not None else None
        if _init_setup_model:
            self._setup_model()

    # --- env -------------------------------------------------------------------------------------------
    @staticmethod
    def _wrap_env(env: GymEnv | Any, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        """Every env the algorithm is given (at creation, ``set_env`` and ``load``) becomes a multi-agent VecEnv."""
        return BaseAlgorithm._wrap_env(to_multiagent_vec_env(env), verbose, monitor_wrapper=False)

    def _check_env(self, env: MultiAgentVecEnv | MultiAgentVecNormalize) -> None:
        if self.agent_layout is not None and env.layout != self.agent_layout:
            raise ValueError(
                f"The env has {env.layout.describe()}, but the model was built for {self.agent_layout.describe()}. "
                "Use an env with the same agents and spaces, or train a new model."
            )

    def set_env(self, env: GymEnv | Any, force_reset: bool = True) -> None:
        """
        Set a new env of the same agents and spaces (checked). Unlike SB3's, the number of env copies may differ:
        the replay buffer is re-laid for the new copies (:meth:`MultiAgentReplayBuffer.set_n_copies`, which keeps
        every stored transition but at most ``n_copies - 1`` of the oldest) and the env is reset.

        :param env: the env (any form the constructor accepts); a raw one given to a model loaded with normalisation
            statistics (and no env) is wrapped in them
        :param force_reset: reset the env before training (always, when the number of copies changes)
        """
        venv = self._wrap_env(env, self.verbose)
        assert isinstance(venv, (MultiAgentVecEnv, MultiAgentVecNormalize))
        venv = self._with_saved_statistics(venv)
        self._check_env(venv)
        if venv.n_copies != self.n_copies:
            if self.replay_buffer is not None:
                dropped = self.replay_buffer.set_n_copies(venv.n_copies)
                if dropped:
                    warnings.warn(
                        f"Re-laying the replay buffer for {venv.n_copies} env copies dropped its {dropped} oldest "
                        "transitions (every copy holds the same number of steps).",
                        stacklevel=2,
                    )
            if isinstance(self.action_noise, VectorizedActionNoise):
                self.action_noise = VectorizedActionNoise(self.action_noise.base_noise, venv.num_envs)
            # SB3's set_env requires the same number of slots; the last observations belong to the old copies.
            self.n_envs, force_reset = venv.num_envs, True
        super().set_env(venv, force_reset=force_reset)
        if force_reset:
            self._last_state = None
            self._policy_state = None

    def set_random_seed(self, seed: int | None = None) -> None:
        """
        Seed SB3's generators (python, numpy, torch, the env copies) and the model's own generator, from which the
        exploration and the replay sampling draw (so a run's randomness does not depend on what else the process
        draws from numpy's global generator).

        :param seed: the seed (None: the model's generator is seeded from the OS, the others are left alone)
        """
        super().set_random_seed(seed)
        self.np_random = np.random.default_rng(seed)
        if self.replay_buffer is not None:
            self.replay_buffer.rng = self.np_random

    # --- model -----------------------------------------------------------------------------------------
    def _setup_model(self) -> None:
        # A file saved by another algorithm (e.g. MADDPG's, loaded with FACMAC.load) builds other networks
        saved_by = getattr(self, "saved_by", None)
        if saved_by is not None and saved_by not in {cls.__name__ for cls in type(self).__mro__}:
            raise TypeError(
                f"This model was saved by {saved_by}; load it with {saved_by}.load, not {type(self).__name__}.load."
            )
        self.saved_by = type(self).__name__
        self._setup_lr_schedule()
        self.critic_lr_schedule = FloatSchedule(self.critic_learning_rate)
        self.set_random_seed(self.seed)
        if self.env is not None:
            self._check_env(self.env)
        assert self.agent_layout is not None, "A model needs an env or a saved agent layout"
        sequence_kwargs: dict[str, Any] = {"seq_len": self.seq_len} if issubclass(self.policy_class, SequencePolicy) else {}
        if self.replay_buffer is None:
            default_buffer = SequenceReplayBuffer if sequence_kwargs else MultiAgentReplayBuffer
            buffer_class = self.replay_buffer_class or default_buffer
            self.replay_buffer = buffer_class(
                self.buffer_size,
                self.observation_space,
                self.action_space,
                layout=self.agent_layout,
                device=self.device,
                n_copies=self.n_copies,
                **sequence_kwargs,
                # n-step returns as SB3 sets them up (the buffer checks n_steps); replay_buffer_kwargs may set them
                **{"n_steps": self.n_steps, "gamma": self.gamma} | self.replay_buffer_kwargs,
            )
        self.replay_buffer.rng = self.np_random
        self.replay_buffer.filled_by = type(self).__name__
        reserved = sorted({"layout", "critic_lr_schedule", *self._policy_arguments()} & set(self.policy_kwargs))
        if reserved:
            raise ValueError(
                f"policy_kwargs {reserved} are set by the algorithm: pass them as the algorithm's own arguments."
            )
        self.policy = self.policy_class(
            self.observation_space,
            self.action_space,
            self.lr_schedule,
            layout=self.agent_layout,
            critic_lr_schedule=self.critic_lr_schedule,
            **self._policy_arguments(),
            **sequence_kwargs,
            **self.policy_kwargs,
        )
        self.policy = self.policy.to(self.device)
        self._convert_train_freq()
        self._create_aliases()
        self.bf16_networks = self._resolve_precision()

    def _resolve_precision(self) -> frozenset[str]:
        """The networks whose update runs in bfloat16, from ``precision``, the policy and this device."""
        return resolve_precision(self.precision, self.device, self.policy)

    def _policy_arguments(self) -> dict[str, Any]:
        """The policy's constructor arguments that the algorithm decides (e.g. the critics' input)."""
        return {}

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.actor_target = self.policy.actor_target
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "actor.optimizer", "critic.optimizer"], []

    def _excluded_save_params(self) -> list[str]:
        # `_last_state` and `_policy_state` are saved, as SB3 saves `_last_obs`: `load(..., force_reset=False)`
        # continues from the saved step with all three. The generator is reseeded from `seed` at load.
        aliases = ["actor", "critic", "actor_target", "critic_target"]
        # `bf16_networks` depends on the device the model is loaded on: decided again at load. A normalised env's
        # statistics are saved with the model (SB3 leaves them out; its VecNormalize pickles without the env).
        excluded = [name for name in super()._excluded_save_params() if name != "_vec_normalize_env"]
        return [*excluded, *aliases, "np_random", "bf16_networks"]

    @classmethod
    def load(
        cls: type[SelfMultiAgentOffPolicyAlgorithm],
        path: Any,
        env: GymEnv | Any = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfMultiAgentOffPolicyAlgorithm:
        """
        SB3's ``load``, and the normalisation a model was trained with: a model saved with a
        :class:`~sb3_marl.common.vec_normalize.MultiAgentVecNormalize` gets its statistics back
        (``get_vec_normalize_env()``), and a raw ``env`` given here is wrapped in them; an env that is normalised
        already keeps its own. Sequence actors saved before their policies moved to :mod:`sb3_marl.common.sequence`
        load too (:func:`~sb3_marl.common.sequence.saved.saved_policy_objects`).

        :param path: the saved model (a path or a file-like object)
        :param env: the env to continue with (any form the constructor accepts), or None
        :param device: the PyTorch device
        :param custom_objects: SB3's: objects to use instead of saved ones
        :param print_system_info: print the saving and the loading system's versions
        :param force_reset: reset the env before training (False: continue from the saved last observations)
        :param kwargs: attributes to set on the model
        :return: the model
        """
        custom_objects = {**saved_policy_objects(path), **(custom_objects or {})}
        model = super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
        # `_vec_normalize_env` is now the saved one (without its env), or None
        if model.env is not None:
            model.env = model._with_saved_statistics(model.env)
            model._vec_normalize_env = unwrap_vec_normalize(model.env)
        return model

    def _with_saved_statistics(
        self, venv: MultiAgentVecEnv | MultiAgentVecNormalize
    ) -> MultiAgentVecEnv | MultiAgentVecNormalize:
        """
        :param venv: an env for this model
        :return: ``venv``; or, where it is raw and the model holds normalisation statistics without an env (a loaded
            model's), those statistics over it
        """
        saved = self._vec_normalize_env
        if isinstance(saved, MultiAgentVecNormalize) and saved.venv is None and isinstance(venv, MultiAgentVecEnv):
            saved.set_venv(venv)
            return saved
        return venv

    def save_checkpoint(self, path: str, compress: bool = False) -> str:
        """
        Write a training checkpoint: the model, the filled part of its replay buffer, its env copies and every random
        generator, atomically (see :mod:`sb3_marl.common.checkpoint`). Resume with :meth:`load_checkpoint`.

        :param path: the file (``.ckpt`` is appended unless it has a suffix)
        :param compress: deflate the buffer's arrays
        :return: the path written
        """
        return checkpoint.save_checkpoint(self, path, compress)

    @classmethod
    def load_checkpoint(
        cls: type[SelfMultiAgentOffPolicyAlgorithm], path: str, env: Any = None, device: th.device | str = "auto"
    ) -> SelfMultiAgentOffPolicyAlgorithm:
        """
        The run of a training checkpoint, to continue with ``learn(total - model.num_timesteps,
        reset_num_timesteps=False)`` exactly as if it had not stopped (see :func:`sb3_marl.common.checkpoint.load_checkpoint`).

        :param path: the checkpoint's file
        :param env: None (the saved env copies), or an env of the same agents, spaces and number of copies
        :param device: the PyTorch device
        :return: the model
        """
        return checkpoint.load_checkpoint(cls, path, env, device)

    def load_replay_buffer(self, path: Any, truncate_last_traj: bool = True) -> None:
        """
        SB3's ``load_replay_buffer``; the loaded buffer samples with the model's generator, and its returns with the
        model's ``n_steps`` and ``gamma`` (it stores one-step transitions).

        :param path: the buffer's file
        :param truncate_last_traj: unused (for HER buffers in SB3)
        """
        buffer = load_from_pkl(path, self.verbose)
        self._check_replay_buffer(buffer, path)
        buffer.device = self.device
        buffer.place_storage()  # saved as numpy: back on this model's device with device_storage
        buffer.rng = self.np_random
        buffer.n_steps, buffer.gamma = self.replay_buffer.n_steps, self.replay_buffer.gamma
        self.replay_buffer = buffer

    def _check_replay_buffer(self, buffer: Any, path: Any) -> None:
        """Refuse a buffer that this model would misread (SB3 only checks that it is a replay buffer)."""
        expected = self.replay_buffer
        if not isinstance(buffer, MultiAgentReplayBuffer):
            raise TypeError(f"{path} holds a {type(buffer).__name__}, not a MultiAgentReplayBuffer.")
        problems = []
        if type(buffer) is not type(expected):
            problems.append(f"it is a {type(buffer).__name__}, this model uses a {type(expected).__name__}")
        if buffer.layout != expected.layout:
            problems.append(f"it holds {buffer.layout.describe()}, this model has {expected.layout.describe()}")
        if buffer.n_copies != expected.n_copies:
            problems.append(f"it holds {buffer.n_copies} env copies, this model's env has {expected.n_copies}")
        if getattr(buffer, "seq_len", None) != getattr(expected, "seq_len", None):
            problems.append(f"its windows are {getattr(buffer, 'seq_len', None)} steps, this model's {self.seq_len}")
        if getattr(buffer, "filled_by", None) not in (None, type(self).__name__):
            problems.append(f"it was filled by {buffer.filled_by}, this model is {type(self).__name__}")
        if problems:
            raise ValueError(f"The replay buffer {path} does not fit this model: {'; '.join(problems)}.")

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """Actor and critic follow their own schedules (``learning_rate`` and ``critic_learning_rate``)."""
        progress = self._current_progress_remaining
        actor_lr, critic_lr = self.lr_schedule(progress), self.critic_lr_schedule(progress)
        self.logger.record("train/learning_rate", actor_lr)
        self.logger.record("train/critic_learning_rate", critic_lr)
        update_learning_rate(self.actor.optimizer, actor_lr)
        update_learning_rate(self.critic.optimizer, critic_lr)

    def exploration_now(self, value: float | Schedule) -> float:
        """
        An exploration setting (``epsilon``, ``noise_rate``) at the current step: the float, or the schedule at
        the progress remaining.

        :param value: the setting
        :return: its value now
        """
        return exploration_now(value, self._current_progress_remaining)

    def _record_exploration(self) -> None:
        """Log ``train/epsilon`` and ``train/noise_rate`` (as the learning rates are logged at each update)."""
        self.logger.record("train/epsilon", self.exploration_now(self.epsilon))
        self.logger.record("train/noise_rate", self.exploration_now(self.noise_rate))

    def _autocast(self, network: str) -> th.autocast:
        """
        The context of a network's forward passes in the update: bfloat16 products where ``bf16_networks`` has
        it, else fp32 (also inside another network's bfloat16 context: the contexts nest).

        :param network: ``"actor"`` or ``"critic"``
        """
        return th.autocast(self.device.type, dtype=th.bfloat16, enabled=network in self.bf16_networks)

    @property
    def n_slots(self) -> int:
        """Number of VecEnv slots, one per (env copy, agent): SB3's ``n_envs``."""
        return self.n_envs

    @property
    def n_copies(self) -> int:
        """Number of env copies (the VecEnv has a slot per copy and agent)."""
        assert self.agent_layout is not None
        return self.n_slots // self.agent_layout.n_agents

    # --- acting ----------------------------------------------------------------------------------------
    # (ignore: for a dict observation the actions are a dict, where SB3's predict returns an array)
    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray | dict[str, np.ndarray], tuple[np.ndarray, ...] | None]:
        """
        The agents' actions, without exploration noise.

        :param observation: the VecEnv's observations, (n_copies * n_agents, obs_dim), or one ``{agent: obs}``
            dict as a PettingZoo ``ParallelEnv`` returns it
        :param state: the policy state (sequence policies), None for MLP policies
        :param episode_start: where an episode starts (resets the state of sequence policies)
        :param deterministic: for discrete actions, each agent's most likely choice (True) or a sample of its
            categorical (False); Box actions are deterministic either way, as SB3's TD3 and DDPG's are (exploration
            noise is applied in training only)
        :return: the actions (per slot, or a dict for a dict) and the next state
        """
        return self.policy.predict(observation, state, episode_start, deterministic)

    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Exploration as in the paper's code base: uniformly random actions before ``learning_starts``; then per
        agent, with probability ``epsilon`` a uniformly random action, else the policy's action plus Gaussian
        noise (``noise_rate``) and the optional SB3 ``action_noise``, clipped. Draws from the model's generator.

        :param learning_starts: env steps of uniformly random actions
        :param action_noise: SB3's action noise, if any
        :param n_envs: the VecEnv's slots (SB3's name)
        :return: actions for ``env.step`` (per slot, env units) and scaled actions for the buffer
            (n_copies, n_agents, act_dim)
        """
        lay = self.agent_layout
        assert lay is not None and self._last_obs is not None
        shape = (self.n_copies, lay.n_agents, lay.max_act_dim)
        rng = self.np_random
        if self.num_timesteps < learning_starts:
            # Sequence policies keep their windows rolling through the random warm-up.
            obs = np.asarray(self._last_obs).reshape(self.n_copies, lay.n_agents, -1)
            self._policy_state = self.policy.advance_state(obs, self._policy_state, self._last_episode_starts)
            scaled = self._uniform_actions(np.ones(shape[:2], dtype=bool))
        else:
            outputs, self._policy_state = self.policy.actor_outputs(
                self._last_obs, self._policy_state, self._last_episode_starts
            )
            if lay.discrete:
                scaled = sample_choices(outputs, lay, rng)
            else:
                scaled = outputs
                noise_rate = self.exploration_now(self.noise_rate)
                if noise_rate > 0:
                    scaled = scaled + noise_rate * rng.standard_normal(shape, dtype=np.float32)
                if action_noise is not None:
                    scaled = scaled + np.asarray(action_noise(), dtype=np.float32).reshape(shape)
                scaled = np.clip(scaled, -1.0, 1.0)
            epsilon = self.exploration_now(self.epsilon)
            if epsilon > 0:
                explore = rng.random(shape[:2]) < epsilon
                if explore.any():
                    scaled[explore] = self._uniform_actions(explore)
        if lay.discrete:
            return self.policy.unscale_action(scaled).reshape(n_envs, lay.max_act_dim), scaled
        scaled *= self.policy.entry_mask
        actions = self.policy.unscale_action(scaled).reshape(n_envs, lay.max_act_dim)
        return actions.astype(np.float32), scaled

    def _uniform_actions(self, where: np.ndarray) -> np.ndarray:
        """
        Uniformly random scaled actions (discrete: choices) for the (copy, agent) pairs where ``where`` is True.

        :param where: (n_copies, n_agents) bools
        :return: (n_copies, n_agents, max_act_dim) where all are True, else (count, max_act_dim)
        """
        lay = self.agent_layout
        assert lay is not None
        every = bool(where.all())
        shape = (*where.shape, lay.max_act_dim) if every else (int(where.sum()), lay.max_act_dim)
        if not lay.discrete:
            return self.np_random.uniform(-1.0, 1.0, size=shape).astype(np.float32)
        nvec = lay.padded_nvec()
        if not every:
            nvec = np.broadcast_to(nvec, (*where.shape, lay.max_act_dim))[where]
        # floor(u * n) is uniform over the n choices; padded sub-actions (n = 1) get 0
        return (self.np_random.random(shape) * nvec).astype(np.int64)

    # --- rollouts --------------------------------------------------------------------------------------
    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        """
        SB3's callback set-up, with a progress bar that counts env steps (SB3's counts VecEnv slots); SB3's plain
        ``EvalCallback`` on a multi-agent VecEnv is refused (:func:`~sb3_marl.common.callbacks.check_eval_callbacks`).
        """
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        check_eval_callbacks(callback)
        if progress_bar:
            callback = CallbackList([callback, EnvStepProgressBarCallback()])
        callback.init_callback(self)
        return callback

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        reset = reset_num_timesteps or self._last_obs is None
        total_timesteps, callback = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        for name, count in self.policy.n_parameters().items():
            self.logger.record(f"config/{name}_parameters", count, exclude="stdout")
        if reset or self._last_state is None:
            self._last_state = self._env_state()
            self._policy_state = None
            if isinstance(self.replay_buffer, SequenceReplayBuffer):
                self.replay_buffer.reset_episodes()
        return total_timesteps, callback

    # (ignore: narrows SB3's signature to the multi-agent buffer and array observations)
    def _store_transition(  # type: ignore[override]
        self,
        replay_buffer: MultiAgentReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """
        Store the joint transition, with terminal observations and states where an episode ended. With a
        :class:`~sb3_marl.common.vec_normalize.MultiAgentVecNormalize` the env's raw observations and states are
        stored (as SB3 stores them), and ``reward`` is the raw one (``collect_rollouts`` passes it).
        """
        assert self._last_obs is not None and self._last_state is not None  # set by _setup_learn
        normalizer = self._vec_normalize_env
        if isinstance(normalizer, MultiAgentVecNormalize):
            last_obs, new_raw_obs = cast(np.ndarray, self._last_original_obs), normalizer.get_original_obs()
        else:
            last_obs, new_raw_obs = self._last_obs, new_obs
        next_obs = deepcopy(new_raw_obs)
        new_state = self._env_state()
        next_state = new_state.copy()
        n_agents = self.env.n_agents
        for slot in np.flatnonzero(dones):
            info = infos[slot]
            if info.get("terminal_observation") is not None:
                next_obs[slot] = info["terminal_observation"]
            if info.get("terminal_state") is not None:
                next_state[slot // n_agents] = info["terminal_state"]
        replay_buffer.add(
            last_obs, next_obs, buffer_action, reward, dones, infos, state=self._last_state, next_state=next_state
        )
        self._last_obs = new_obs
        if normalizer is not None:
            self._last_original_obs = new_raw_obs
        self._last_state = new_state

    def _env_state(self) -> np.ndarray:
        """:return: the env's global state of each copy, raw (what the replay buffer stores)"""
        normalizer = self._vec_normalize_env
        return normalizer.get_original_state() if isinstance(normalizer, MultiAgentVecNormalize) else self.env.get_state()

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        """One episode record per env copy (every slot of a copy carries the same one)."""
        assert self.ep_info_buffer is not None and self.ep_success_buffer is not None
        n_agents = self.env.n_agents
        for copy in range(self.env.n_copies):
            info = infos[copy * n_agents]
            if info.get("episode") is not None:
                self.ep_info_buffer.append(info["episode"])
            if info.get("is_success") is not None and dones is not None and dones[copy * n_agents]:
                self.ep_success_buffer.append(info["is_success"])

    def dump_logs(self) -> None:
        """SB3's logs (``rollout/ep_rew_mean`` is the team return) plus each agent's mean episode return."""
        assert self.ep_info_buffer is not None
        if len(self.ep_info_buffer) > 0 and "agent_returns" in self.ep_info_buffer[0]:
            for agent in self.ep_info_buffer[0]["agent_returns"]:
                self.logger.record(
                    f"rollout/ep_rew_mean_{agent}", safe_mean([ep["agent_returns"][agent] for ep in self.ep_info_buffer])
                )
        super().dump_logs()

    # (ignore: narrows SB3's signature to the multi-agent VecEnv and buffer)
    def collect_rollouts(  # type: ignore[override]
        self,
        env: MultiAgentVecEnv,
        callback: BaseCallback,
        train_freq: TrainFreq,
        replay_buffer: MultiAgentReplayBuffer,
        action_noise: ActionNoise | None = None,
        learning_starts: int = 0,
        log_interval: int | None = None,
    ) -> RolloutReturn:
        """
        Collect joint transitions into the replay buffer, as SB3's ``collect_rollouts`` but counting one
        timestep per step of each env copy and one episode per finished copy.

        :param env: the multi-agent VecEnv
        :param callback: called at each step
        :param train_freq: how much experience to collect (steps of all copies, or episodes)
        :param replay_buffer: the buffer to fill
        :param action_noise: the SB3 action noise, if any
        :param learning_starts: env steps of random actions before the policy acts
        :param log_interval: log every ``log_interval`` episodes
        :return: the rollout summary
        """
        self.policy.set_training_mode(False)
        num_collected_steps, num_collected_episodes = 0, 0
        n_copies, n_agents = env.n_copies, env.n_agents
        # SB3's own checks (asserts there): an empty rollout would never end; episodes of several copies end apart
        if train_freq.frequency < 1:
            raise ValueError(f"train_freq must collect at least one step or episode, got {train_freq.frequency}.")
        if n_copies > 1 and train_freq.unit == TrainFrequencyUnit.EPISODE:
            raise ValueError(
                f"train_freq in episodes needs one env copy, as in SB3; this env has {n_copies}: give train_freq in "
                "steps (of all copies)."
            )
        callback.on_rollout_start()
        continue_training = True
        while should_collect_more_steps(train_freq, num_collected_steps, num_collected_episodes):
            actions, buffer_actions = self._sample_action(learning_starts, action_noise, env.num_envs)
            new_obs, rewards, dones, infos = env.step(actions)
            self.num_timesteps += n_copies
            num_collected_steps += 1

            callback.update_locals(locals())
            if not callback.on_step():
                return RolloutReturn(num_collected_steps * n_copies, num_collected_episodes, continue_training=False)

            self._update_info_buffer(infos, dones)
            # the env's rewards are stored (a normalised env's scale is applied at sampling, as SB3 does)
            raw_rewards = rewards if self._vec_normalize_env is None else self._vec_normalize_env.get_original_reward()
            self._store_transition(replay_buffer, buffer_actions, new_obs, raw_rewards, dones, infos)
            self._last_episode_starts = dones
            self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
            self._on_step()

            for copy in range(n_copies):
                if dones[copy * n_agents]:
                    num_collected_episodes += 1
                    self._episode_num += 1
                    if action_noise is not None:
                        slots = list(range(copy * n_agents, (copy + 1) * n_agents))
                        action_noise.reset(**({"indices": slots} if env.num_envs > 1 else {}))
                    if log_interval is not None and self._episode_num % log_interval == 0:
                        self.dump_logs()
        callback.on_rollout_end()
        return RolloutReturn(num_collected_steps * n_copies, num_collected_episodes, continue_training)
