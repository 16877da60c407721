import gymnasium as gym
import numpy as np
import pytest
import supersuit as ss
import torch as th
from conftest import TINY, spread, tag, team_spread
from gymnasium import spaces
from mpe2 import simple_spread_v4
from toy_envs import ToyEnv

from sb3_marl import MADDPG, MADDPG_L
from sb3_marl.common.vec_env import MultiAgentVecEnv
from sb3_marl.envs import make_env, make_vec_env


def test_aec_env():
    with pytest.raises(TypeError, match="AEC env.*parallel_env"):
        MADDPG("MlpPolicy", simple_spread_v4.env(continuous_actions=True))


def test_mixed_box_and_discrete_actions():
    with pytest.raises(TypeError, match="mix Box and discrete.*all discrete"):
        MADDPG("MlpPolicy", ToyEnv(act_nvec=[None, 3]))


def test_unsupported_action_space():
    class MultiBinaryEnv(ToyEnv):
        def action_space(self, agent):
            return spaces.MultiBinary(3)

    with pytest.raises(TypeError, match="agent_0.*MultiBinary.*Box, Discrete or 1-D MultiDiscrete"):
        MADDPG("MlpPolicy", MultiBinaryEnv())


def test_action_noise_with_discrete_actions():
    from stable_baselines3.common.noise import NormalActionNoise

    with pytest.raises(ValueError, match="action_noise.*discrete.*categoricals"):
        MADDPG("MlpPolicy", simple_spread_v4.parallel_env(), action_noise=NormalActionNoise(np.zeros(1), np.ones(1)))


def test_gumbel_temperature_must_be_positive():
    with pytest.raises(ValueError, match="gumbel_temperature must be positive"):
        MADDPG("MlpPolicy", simple_spread_v4.parallel_env(), policy_kwargs={"gumbel_temperature": 0.0})


@pytest.mark.parametrize(
    "space", [spaces.Dict({"x": spaces.Box(-1, 1, (2,))}), spaces.Tuple([spaces.Box(-1, 1, (2,))])], ids=["dict", "tuple"]
)
def test_dict_and_tuple_observations(space):
    with pytest.raises(TypeError, match="Dict and Tuple observations are not supported"):
        MADDPG("MlpPolicy", ToyEnv(obs_space=space))


def test_single_agent_gymnasium_env():
    with pytest.raises(TypeError, match="single-agent gymnasium env.*TD3"):
        MADDPG("MlpPolicy", gym.make("Pendulum-v1"))


def test_single_agent_vec_env():
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    with pytest.raises(TypeError, match="single-agent VecEnv"):
        MADDPG("MlpPolicy", sb3_make_vec_env("Pendulum-v1"))


def test_agents_leaving_mid_episode():
    model = MADDPG("MlpPolicy", ToyEnv(leave_at=3), **TINY)
    with pytest.raises(ValueError, match=r"Agents \['agent_0'\] left the episode.*black_death_v3"):
        model.learn(20)


def test_mismatched_spaces_at_load(tmp_path):
    MADDPG("MlpPolicy", spread(3), **TINY).save(tmp_path / "model")
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        MADDPG.load(tmp_path / "model", env=tag())


def test_mismatched_agents_same_spaces(tmp_path):
    # Same per-slot spaces, other number of agents: caught by the agent layout check.
    MADDPG("MlpPolicy", ToyEnv(n_agents=2), **TINY).save(tmp_path / "model")
    with pytest.raises(ValueError, match="3 agents.*built for 2 agents"):
        MADDPG.load(tmp_path / "model", env=ToyEnv(n_agents=3))
    model = MADDPG.load(tmp_path / "model", env=ToyEnv(n_agents=2))
    with pytest.raises(ValueError, match="3 agents.*built for 2 agents"):
        model.set_env(make_vec_env(lambda: ToyEnv(n_agents=3), n_copies=1))


def test_mismatched_spaces_at_set_env():
    model = MADDPG_L("MlpPolicy", spread(3), **TINY)
    with pytest.raises(ValueError, match="The env has 4 agents.*but the model was built for 3 agents"):
        model.set_env(tag())


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"epsilon": 1.5}, "epsilon"),
        ({"noise_rate": -0.1}, "noise_rate"),
        ({"replay_buffer_class": object}, "replay_buffer_class"),
    ],
)
def test_bad_hyperparameters(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        MADDPG("MlpPolicy", spread(), **kwargs)


@pytest.mark.parametrize(
    "train_freq,n_envs,match",
    [(0, 1, "at least one step or episode, got 0"), ((1, "episode"), 2, "in episodes needs one env copy.*has 2")],
)
def test_train_freq_that_sb3_refuses(train_freq, n_envs, match):
    model = MADDPG("MlpPolicy", make_vec_env(spread, n_copies=n_envs), train_freq=train_freq, **TINY)
    with pytest.raises(ValueError, match=match):
        model.learn(50)


def test_bad_observation_shape_to_predict():
    model = MADDPG("MlpPolicy", spread(), **TINY)
    with pytest.raises(ValueError, match="does not fit 3 agents"):
        model.predict(np.zeros((3, 7), np.float32))


# --- non-finite values: stopped at the boundary with the copy, agent, step and field named ---------------------


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("obs", np.nan, r"Env copy 1 returned a non-finite observation for agent 'agent_1' at step 3 of its episode"),
        ("reward", np.inf, r"Env copy 1 returned a non-finite reward for agent 'agent_1' at step 3 of its episode"),
        ("state", np.nan, r"Env copy 1 returned a non-finite global state at step 3 of its episode"),
    ],
)
def test_non_finite_env_values(field, value, match):
    good = lambda: ToyEnv()  # noqa: E731
    bad = lambda: ToyEnv(bad_at=3, bad_field=field, bad_value=value)  # noqa: E731
    env = MultiAgentVecEnv([good, bad])
    model = MADDPG("MlpPolicy", env, **TINY)
    with pytest.raises(ValueError, match=match + r".*\(step 3 of this VecEnv\).*check_finite=False"):
        model.learn(20)
    # the check can be turned off: the NaN then reaches the buffer
    unchecked = MADDPG("MlpPolicy", MultiAgentVecEnv([good, bad], check_finite=False), **TINY).learn(10)
    assert unchecked.num_timesteps == 10


def test_non_finite_action_and_loss(tmp_path):
    model = MADDPG("MlpPolicy", spread(), seed=0, **TINY).learn(60)
    with th.no_grad():
        next(model.actor.parameters()).fill_(float("nan"))
    with pytest.raises(ValueError, match=r"Env copy 0, agent 'agent_0', step \d+ of its episode.*action.*not finite"):
        model.learn(10, reset_num_timesteps=False)
    # A non-finite loss stops before the update changes anything (inf rewards, the env check off)
    env = make_vec_env(lambda: ToyEnv(bad_at=2, bad_field="reward", bad_value=np.inf), check_finite=False)
    model = MADDPG("MlpPolicy", env, seed=0, **{**TINY, "learning_starts": 30})
    model.learn(30)
    path = model.save_checkpoint(tmp_path / "before")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    with pytest.raises(FloatingPointError, match=r"critic loss is (inf|nan) at update 1 .*intact.*critic_learning_rate"):
        model.learn(10, reset_num_timesteps=False)
    assert all(th.equal(v, before[k]) for k, v in model.policy.state_dict().items())
    assert MADDPG.load_checkpoint(path).num_timesteps == 30


def test_scenarios_refuse_nan_actions():
    env = make_env("spread-3a")
    env.reset(seed=0)
    actions = {agent: np.full(5, np.nan, np.float32) for agent in env.agents}
    with pytest.raises(ValueError, match="cannot take a NaN or infinite action: agent_0"):
        env.step(actions)


# --- inputs that used to get raw or misleading errors -------------------------------------------------------------


def test_black_death_wrapped_env_object_works():
    model = MADDPG("MlpPolicy", ss.black_death_v3(ToyEnv(leave_at=3)), **TINY).learn(60)
    # the agent that left stays with zero observations until the episode ends
    assert model.num_timesteps == 60 and (model.replay_buffer.observations[4:10, 0, 0] == 0).all()


def test_multiwalker_with_walkers_that_fall_trains():
    multiwalker_v10 = pytest.importorskip("pettingzoo.sisl.multiwalker_v10")
    env = make_vec_env(lambda: multiwalker_v10.parallel_env(), seed=0)
    model = MADDPG("MlpPolicy", env, seed=0, **{**TINY, "learning_starts": 600}).learn(800)
    # episodes ended by a fall (before the 500-step limit), and training went on past them
    assert len(model.ep_info_buffer) >= 3 and min(ep["l"] for ep in model.ep_info_buffer) < 500
    assert model._n_updates == 200 and model.replay_buffer.dones[:800].any()


def test_load_replay_buffer_refuses_what_does_not_fit(tmp_path):
    source = MADDPG("MlpPolicy", make_vec_env(spread, n_copies=2, seed=0), seed=0, **TINY).learn(60)
    source.save_replay_buffer(tmp_path / "buffer")
    for other, match in [
        (MADDPG("MlpPolicy", make_vec_env(spread, n_copies=1), **TINY), "holds 2 env copies, this model's env has 1"),
        (MADDPG("MlpPolicy", make_vec_env(tag, n_copies=2), **TINY), "it holds 3 agents.*this model has 4 agents"),
        (MADDPG("LstmPolicy", make_vec_env(spread, n_copies=2), seq_len=3, **TINY), "SequenceReplayBuffer"),
        (MADDPG_L("MlpPolicy", make_vec_env(spread, n_copies=2), **TINY), "filled by MADDPG, this model is MADDPG_L"),
    ]:
        buffer = other.replay_buffer
        with pytest.raises(ValueError, match=match):
            other.load_replay_buffer(tmp_path / "buffer")
        assert other.replay_buffer is buffer  # the model keeps its own


@pytest.mark.parametrize(
    "kwargs,match",
    [({"buffer_size": 0}, "buffer_size.*integer >= 1, got 0"), ({"batch_size": 0}, "batch_size.*integer >= 1, got 0")],
)
def test_sizes_below_one(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MADDPG("MlpPolicy", spread(), **kwargs)


def test_predict_dict_with_wrong_observation_sizes():
    model = MADDPG("MlpPolicy", tag(), **TINY)
    env = tag()
    obs, _ = env.reset(seed=0)
    model.predict(obs)  # the right sizes work
    for size in (15, 17):  # the good agent's observation has 14 entries, the adversaries' 16
        wrong = {**obs, "adversary_0": np.zeros(size, np.float32)}
        with pytest.raises(ValueError, match=f"agent 'adversary_0' has {size} entries; its observation space has 16"):
            model.predict(wrong)


def test_loading_another_algorithms_file(tmp_path):
    from sb3_marl import FACMAC, MATD3

    MADDPG("MlpPolicy", team_spread(), **TINY).save(tmp_path / "maddpg")
    for algo in (FACMAC, MATD3):
        with pytest.raises(TypeError, match="saved by MADDPG; load it with MADDPG.load"):
            algo.load(tmp_path / "maddpg")


def test_malformed_zoo_params_name_the_parameter():
    from sb3_marl.zoo.train import train

    with pytest.raises(ValueError, match=r"-params policy:LstmPolicy: the value of 'policy'.*NameError.*inner quotes"):
        train(["--algo", "maddpg", "--env", "spread-3a", "-params", "policy:LstmPolicy"])
    with pytest.raises(ValueError, match=r"-params batch_size:\(32: the value of 'batch_size'.*SyntaxError"):
        train(["--algo", "maddpg", "--env", "spread-3a", "-params", "batch_size:(32"])


def test_a_buffer_size_the_machine_cannot_hold_names_buffer_size():
    # numpy's own error says "Unable to allocate 3.07 PiB for an array with shape ..."; per joint transition on
    # spread-9a: 9 agents x (2 observations of 48 floats, 5 action floats, reward, done, timeout) = 3,744 bytes
    with pytest.raises(MemoryError, match=r"buffer_size=2000000000000 needs 6,973,743.4 GiB for its arrays "
                                          r"\(2,000,000,000,000 joint transitions of 3,744 bytes\), more than this "
                                          r"machine can allocate \([\d,.]+ GiB available\): lower buffer_size"):
        MADDPG("MlpPolicy", make_vec_env("spread-9a", seed=0), buffer_size=2_000_000_000_000)


@pytest.mark.parametrize("fused, syncs", [(True, True), (False, True), (True, False)])
def test_a_non_finite_loss_mid_call_leaves_the_model_as_after_the_update_before(fused, syncs):
    """
    From the second update of a four-update call on, the critic loss is NaN: the error names that update, and the
    parameters, the targets and the optimizers' states are those of a run that made the first update only. With
    fused Adam where reading a loss syncs (an accelerator; pretended here) the steps are skipped on the device and
    the error comes at the call's end; with an optimizer that cannot skip, or on the CPU, before the step.
    """
    settings = {**TINY, "policy_kwargs": {**TINY["policy_kwargs"], "optimizer_kwargs": {"fused": fused}}}
    models = [MADDPG("MlpPolicy", make_vec_env(spread, seed=0), seed=0, **settings).learn(50) for _ in range(2)]
    reference, broken = models
    broken._reading_a_loss_syncs = lambda: syncs
    reference.train(gradient_steps=1, batch_size=32)
    critic_loss = broken._critic_loss
    calls = iter(range(100))

    def nan_from_the_second(data):
        loss, n_terms = critic_loss(data)
        return (loss * float("nan") if next(calls) >= 1 else loss), n_terms

    broken._critic_loss = nan_from_the_second
    with pytest.raises(FloatingPointError, match=r"The critic loss is nan at update 2 .*intact"):
        broken.train(gradient_steps=4, batch_size=32)
    for key, value in reference.policy.state_dict().items():
        assert th.equal(broken.policy.state_dict()[key], value), key
    for name in ("actor", "critic"):
        ours, theirs = getattr(broken, name).optimizer.state_dict(), getattr(reference, name).optimizer.state_dict()
        for index, state in theirs["state"].items():
            assert all(th.equal(ours["state"][index][key], value) for key, value in state.items())
        assert "found_inf" not in vars(getattr(broken, name).optimizer)
