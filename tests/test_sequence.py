"""Sequence actors and the windowed sequence replay buffer."""

import numpy as np
import pytest
import torch as th
from conftest import SEQUENCE_POLICIES, TINY, for_policy, spread, team_spread
from toy_envs import CueEnv

from sb3_marl import FACMAC, IDDPG, MADDPG, MADDPG_L, MATD3, evaluate_policy
from sb3_marl.common.buffers import MultiAgentReplayBuffer, SequenceReplayBuffer
from sb3_marl.common.sequence.attention import AgentAttentionExtractor
from sb3_marl.common.sequence.gru import AgentGRU
from sb3_marl.common.sequence.lstm import AgentLSTM
from sb3_marl.envs import make_vec_env

SEQ_TINY = {**TINY, "policy_kwargs": {"net_arch": [16], "hidden_size": 16, "ff_dim": 32}}


def _filled_buffer(seq_len, episode_lens, n_steps, buffer_size):
    """
    A buffer of 1-agent copies whose observation is (episode id, step in episode): copy c has episodes of length
    ``episode_lens[c]``. Returns the buffer and, per copy, the list of (episode, step) written, oldest first.
    """
    env = make_vec_env(lambda: CueEnv(n_agents=1))
    n_copies = len(episode_lens)
    buf = SequenceReplayBuffer(
        buffer_size * n_copies, env.observation_space, env.action_space, layout=env.layout, n_copies=n_copies, seq_len=seq_len
    )
    history = [[] for _ in range(n_copies)]
    for t in range(n_steps):
        obs = np.array([[t // length, t % length] for length in episode_lens], np.float32)
        next_obs = obs + [0, 1]
        done = np.array([(t % length) == length - 1 for length in episode_lens])
        buf.add(obs, next_obs, np.zeros((n_copies, 1, 1)), np.zeros(n_copies), done, [{}] * n_copies,
                state=np.zeros((n_copies, env.layout.state_dim)), next_state=np.zeros((n_copies, env.layout.state_dim)))
        for c in range(n_copies):
            history[c].append(tuple(obs[c]))
    return buf, history


@pytest.mark.parametrize("seq_len", [1, 3, 6])
def test_windows_never_mix_episodes(seq_len):
    # Two copies with episodes of 4 and 5 steps; 23 steps into a buffer of 10 per copy: it wrapped twice.
    buf, history = _filled_buffer(seq_len, episode_lens=[4, 5], n_steps=23, buffer_size=10)
    assert buf.full
    positions = np.repeat(np.arange(10), 2)
    copies = np.tile([0, 1], 10)
    sample = buf._gather(positions, copies)
    windows, mask = (x.numpy() for x in sample.actor_inputs)
    next_windows, next_mask = (x.numpy() for x in sample.next_actor_inputs)
    for i, (pos, c) in enumerate(zip(positions, copies, strict=True)):
        # Buffer position `pos` holds the step written at time t: the newest one with t % 10 == pos.
        t = max(s for s in range(23) if s % 10 == pos)
        step = history[c][t][1]
        for k in range(seq_len):
            back = seq_len - 1 - k  # steps before the current one
            expected_valid = back <= step and t - back >= 23 - 10  # same episode, and not overwritten
            assert mask[i, k] == expected_valid, (pos, c, k)
            expected = history[c][t - back] if expected_valid else (0.0, 0.0)
            np.testing.assert_array_equal(windows[0, i, k], expected)
        # The next window is the window shifted by one step, ending at the next observation.
        np.testing.assert_array_equal(next_windows[0, i, :-1], windows[0, i, 1:])
        np.testing.assert_array_equal(next_mask[i, :-1], mask[i, 1:])
        np.testing.assert_array_equal(next_windows[0, i, -1], np.array(history[c][t]) + [0, 1])
        assert next_mask[i, -1]


def test_windows_before_the_buffer_wraps():
    buf, _ = _filled_buffer(3, episode_lens=[10], n_steps=5, buffer_size=8)
    sample = buf._gather(np.arange(5), np.zeros(5, dtype=int))
    mask = sample.actor_inputs[1].numpy()
    np.testing.assert_array_equal(mask, [[0, 0, 1], [0, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 1]])


def test_memory_does_not_grow_with_seq_len():
    env = make_vec_env(spread)
    flat = MultiAgentReplayBuffer(1000, env.observation_space, env.action_space, layout=env.layout)
    sizes = {
        seq_len: SequenceReplayBuffer(1000, env.observation_space, env.action_space, layout=env.layout, seq_len=seq_len).nbytes
        for seq_len in (5, 20, 50)
    }
    assert len(set(sizes.values())) == 1
    assert sizes[5] - flat.nbytes == 1000  # one episode-start flag per step


@pytest.mark.parametrize("policy", SEQUENCE_POLICIES)
def test_predict_step_by_step_equals_batched_windows(policy):
    env = make_vec_env(spread, n_copies=2, seed=0)
    model = MADDPG(policy, env, seq_len=4, seed=0, **for_policy(policy, SEQ_TINY)).learn(120)
    # Play one episode (and a bit of the next) with predict, one step at a time, keeping the state.
    buf = SequenceReplayBuffer(
        200, env.observation_space, env.action_space, layout=env.layout, n_copies=2, seq_len=4
    )
    obs, state, starts = env.reset(), None, np.ones(env.num_envs, dtype=bool)
    played = []
    for _ in range(30):
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        new_obs, rewards, dones, infos = env.step(actions)
        buf.add(obs, new_obs, model.policy.scale_action(actions.reshape(2, 3, -1)), rewards, dones, infos,
                state=np.zeros((2, 54)), next_state=np.zeros((2, 54)))
        played.append(actions)
        obs, starts = new_obs, dones
    # The same actions from the buffer's windows, all steps in one batched call.
    positions = np.repeat(np.arange(30), 2)
    copies = np.tile([0, 1], 30)
    sample = buf._gather(positions, copies)
    with th.no_grad():
        batched = model.actor(*sample.actor_inputs).numpy()  # (n_agents, batch, act_dim)
    expected = model.policy.scale_action(np.stack(played).reshape(30, 2, 3, -1)).reshape(60, 3, -1)
    np.testing.assert_allclose(batched.transpose(1, 0, 2), expected, atol=1e-5)


@pytest.mark.parametrize("policy, n_layers", [("AttentionPolicy", 1), ("TransformerPolicy", 1), ("TransformerPolicy", 2)])
def test_last_position_path_equals_every_position(policy, n_layers):
    """
    The last attention block computes the last position's output only: 10 updates from the same buffer give the
    parameters of the reference path, which computes every position's, up to float rounding (dropout off: with it the
    random draws differ).
    """
    settings = for_policy(
        policy, {"policy_kwargs": {"net_arch": [16], "hidden_size": 16, "ff_dim": 32, "dropout": 0.0, "n_layers": n_layers}}
    )
    models = [
        MADDPG(policy, make_vec_env(spread, seed=0), seq_len=6, learning_starts=60, batch_size=32, seed=0,
               **settings).learn(60)
        for _ in range(2)
    ]
    for actor in (models[1].actor, models[1].actor_target):
        actor.extractor.last_query_only = False
    for model in models:
        model.train(gradient_steps=10, batch_size=32)
    for fast, reference in zip(models[0].policy.parameters(), models[1].policy.parameters(), strict=True):
        th.testing.assert_close(fast, reference, rtol=0, atol=1e-4)  # a tenth of one Adam step of the actor (lr 1e-3)


def _window(seq_len: int, input_dim: int) -> tuple[th.Tensor, th.Tensor]:
    """Windows of 3 agents, batch 16, some with a masked prefix (zeros there, as the buffer writes them)."""
    windows = th.randn(3, 16, seq_len, input_dim)
    mask = th.ones(16, seq_len, dtype=th.bool)
    mask[:5, : seq_len - 1] = False
    mask[5:9, : seq_len // 2] = False
    return windows * mask[None, :, :, None], mask


def _gradients(module: th.nn.Module, windows: th.Tensor, mask: th.Tensor, bf16: bool = False):
    """The output and the gradients of a random linear function of it (not of its square: LayerNorm makes that
    constant) with respect to the windows and every parameter."""
    module.zero_grad()
    windows = windows.clone().requires_grad_(True)
    with th.autocast("cpu", dtype=th.bfloat16, enabled=bf16):
        out = module(windows, mask)
    (out.float() * th.randn(out.shape, generator=th.Generator().manual_seed(1))).sum().backward()
    grads = {name: param.grad for name, param in module.named_parameters()}
    return out.detach(), windows.grad, grads


@pytest.mark.parametrize("seq_len", [1, 2, 6])
def test_lstm_backward_equals_autograd(seq_len):
    """
    The LSTM's hand-written backward against autograd step by step: the same output and window gradient, bit for
    bit, and the same weight gradients up to the order of their sums (one product over all steps instead of one per
    step, time-major rows); under bf16 autocast, within its rounding.
    """
    th.manual_seed(0)
    lstm = AgentLSTM(3, 5, 8)
    windows, mask = _window(seq_len, 5)
    for bf16, atol in ((False, 1e-6), (True, 2e-2)):
        fast = _gradients(lstm, windows, mask, bf16)
        lstm.hand_backward = False
        reference = _gradients(lstm, windows, mask, bf16)
        lstm.hand_backward = True
        if not bf16:
            assert th.equal(fast[0], reference[0]) and th.equal(fast[1], reference[1])
        for name, grad in reference[2].items():
            if grad is None:  # with one step, the hidden-to-gates weights reach nothing
                assert seq_len == 1 and name == "hidden_gates" and fast[2][name] is None
                continue
            th.testing.assert_close(fast[2][name], grad, rtol=0, atol=atol * grad.abs().max().item(), msg=name)


@pytest.mark.parametrize("kind, n_layers", [("attention", 1), ("transformer", 1), ("transformer", 2)])
def test_folded_attention_gradients(kind, n_layers):
    """
    The last block's folded attention (and the one block's folded embedding) against the every-position path: the
    same output and gradients up to float rounding; the last block's key bias gets no gradient, its true gradient
    being zero (the softmax cancels it).
    """
    th.manual_seed(0)
    ff_dim = None if kind == "attention" else 32
    extractor = AgentAttentionExtractor(3, 5, 6, hidden_size=16, n_heads=4, ff_dim=ff_dim, dropout=0.0, n_blocks=n_layers)
    windows, mask = _window(6, 5)
    fast = _gradients(extractor, windows, mask)
    extractor.last_query_only = False
    reference = _gradients(extractor, windows, mask)
    th.testing.assert_close(fast[0], reference[0], rtol=0, atol=1e-5)
    th.testing.assert_close(fast[1], reference[1], rtol=0, atol=1e-5 * reference[1].abs().max().item())
    assert fast[2][f"blocks.{n_layers - 1}.key.bias"] is None
    for name, grad in reference[2].items():
        if name.endswith("key.bias"):  # zero in exact arithmetic: rounding noise in the reference, every block
            assert grad.abs().max() < 1e-5 and (fast[2][name] is None or fast[2][name].abs().max() < 1e-5)
        else:
            th.testing.assert_close(fast[2][name], grad, rtol=0, atol=1e-5 * grad.abs().max().item(), msg=name)


def test_gru_is_torchs_gru_per_agent():
    """Each agent's AgentGRU computes torch.nn.GRU's last hidden state; a masked prefix is as if skipped."""
    th.manual_seed(0)
    n_agents, batch, seq_len, input_dim, hidden = 3, 4, 6, 5, 8
    gru = AgentGRU(n_agents, input_dim, hidden)
    x = th.randn(n_agents, batch, seq_len, input_dim)
    mask = th.ones(batch, seq_len, dtype=th.bool)
    mask[1, :2] = False  # the second window starts two steps late
    x[:, 1, :2] = 0.0
    out = gru(x, mask)
    for agent in range(n_agents):
        reference = th.nn.GRU(input_dim, hidden, batch_first=True)
        with th.no_grad():
            reference.weight_ih_l0.copy_(gru.input_gates.weight[agent].t())
            reference.bias_ih_l0.copy_(gru.input_gates.bias[agent, 0])
            reference.weight_hh_l0.copy_(gru.hidden_gates[agent].t())
            reference.bias_hh_l0.copy_(gru.hidden_bias[agent, 0])
        for b in range(batch):
            start = 2 if b == 1 else 0
            expected = reference(x[agent, b : b + 1, start:])[1][0, 0]
            th.testing.assert_close(out[agent, b], expected, rtol=1e-5, atol=1e-6)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:precision=.*run emulated")
def test_memory_task_needs_the_lstm():
    """Measured (1500 steps, 50 episodes): LstmPolicy -0.00, MlpPolicy -5.61 at seed 0, -6.16 at seed 1 (the bound for
    no memory: -6); 3000 steps gave the same -0.00 and -5.54 at twice the cost."""

    def train(policy, **kwargs):
        model = MADDPG(
            policy,
            make_vec_env(CueEnv, seed=0),
            learning_starts=500,
            batch_size=64,
            learning_rate=1e-3,
            critic_learning_rate=1e-3,
            seed=0,
            policy_kwargs={"net_arch": [32, 32]},
            **kwargs,
        ).learn(1500)
        eval_env = make_vec_env(CueEnv)
        eval_env.seed(99)
        return evaluate_policy(model, eval_env, n_eval_episodes=50)[0]

    lstm, mlp = train("LstmPolicy", seq_len=4), train("MlpPolicy")
    assert lstm > -1.0 and mlp < -4.0, f"LSTM {lstm:.2f}, MLP {mlp:.2f}"
    # Learning parity of precision="bf16" (measured, seed 0: -0.00 as in fp32)
    # every network in bfloat16, as it runs on hardware with bfloat16 units ("bf16" would choose fp32 at seq_len 4)
    lstm_bf16 = train("LstmPolicy", seq_len=4, precision={"actor": "bf16", "critic": "bf16"})
    assert lstm_bf16 > -1.0, f"LSTM in bf16 {lstm_bf16:.2f}"
    gru = train("GruPolicy", seq_len=4)  # the other recurrent actor remembers the cue as well
    assert gru > -1.0, f"GRU {gru:.2f}"


@pytest.mark.slow
@pytest.mark.parametrize("algo", [MADDPG, MADDPG_L, IDDPG, MATD3, FACMAC])
@pytest.mark.parametrize("policy", SEQUENCE_POLICIES)
def test_every_algorithm_and_sequence_policy(tmp_path, algo, policy):
    env_fn = team_spread if algo is FACMAC else spread
    env = make_vec_env(env_fn, n_copies=2, seed=0)
    model = algo(policy, env, seq_len=3, seed=0, **for_policy(policy, SEQ_TINY)).learn(200)
    assert isinstance(model.replay_buffer, SequenceReplayBuffer) and model.replay_buffer.seq_len == 3
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model", env=None)
    assert loaded.seq_len == 3 and type(loaded.policy) is type(model.policy)
    obs, state_a, state_b = env.reset(), None, None
    starts = np.ones(env.num_envs, dtype=bool)
    for _ in range(6):
        a, state_a = model.predict(obs, state=state_a, episode_start=starts)
        b, state_b = loaded.predict(obs, state=state_b, episode_start=starts)
        np.testing.assert_array_equal(a, b)
        obs, _, starts, _ = env.step(a)
    # Same seed, same parameters.
    settings = for_policy(policy, SEQ_TINY)
    again = algo(policy, make_vec_env(env_fn, n_copies=2, seed=0), seq_len=3, seed=0, **settings).learn(200)
    for key, value in model.get_parameters()["policy"].items():
        th.testing.assert_close(again.get_parameters()["policy"][key], value, rtol=0, atol=0)


def test_dropout_off_in_targets_and_at_prediction():
    env = make_vec_env(spread, seed=0)
    model = MADDPG("TransformerPolicy", env, seq_len=5, seed=0, **TINY).learn(80)
    assert not model.actor_target.training and not model.policy.actor_target.extractor.blocks[0].training
    obs = env.reset()
    first, _ = model.predict(obs)
    second, _ = model.predict(obs)
    np.testing.assert_array_equal(first, second)
    model.policy.set_training_mode(True)  # in training mode dropout is active: the actor becomes stochastic
    windows = th.randn(3, 8, 5, 18)
    mask = th.ones(8, 5, dtype=th.bool)
    assert not th.equal(model.actor(windows, mask), model.actor(windows, mask))


def test_state_resets_at_episode_start():
    env = make_vec_env(spread, seed=0)
    model = MADDPG("LstmPolicy", env, seq_len=4, seed=0, **TINY)
    obs = env.reset()
    _, state = model.predict(obs)
    _, state = model.predict(obs, state=state)
    assert state[1].sum() == 2
    _, state = model.predict(obs, state=state, episode_start=np.ones(3, dtype=bool))
    assert state[1].tolist() == [[False, False, False, True]] and not state[0][:, :, :-1].any()


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"policy": "LstmPolicy", "seq_len": 0}, "seq_len is the window length.*integer >= 1, got 0"),
        ({"policy": "MlpPolicy", "seq_len": 5}, "seq_len=5 is for sequence policies"),
        ({"policy": "LstmPolicy", "replay_buffer_class": MultiAgentReplayBuffer}, "need a SequenceReplayBuffer"),
    ],
)
def test_sequence_errors(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        MADDPG(env=spread(), **kwargs)


def test_wrong_state_shape():
    model = MADDPG("LstmPolicy", spread(), seq_len=4, **TINY)
    with pytest.raises(ValueError, match="policy state holds windows"):
        model.predict(make_vec_env(spread, n_copies=2).reset(), state=(np.zeros((1, 3, 4, 18)), np.zeros((1, 4), bool)))


def test_every_kind_has_its_facmac_policy_and_takes_only_its_own_hyperparameters():
    from sb3_marl.common.sequence import SEQUENCE_POLICIES as KINDS
    from sb3_marl.facmac.policies import FACMAC_SEQUENCE_POLICIES, POLICY_ALIASES

    assert set(FACMAC_SEQUENCE_POLICIES) == set(KINDS)
    for kind, policy in KINDS.items():
        assert issubclass(FACMAC_SEQUENCE_POLICIES[kind], policy) and FACMAC_SEQUENCE_POLICIES[kind].kind == kind
        assert POLICY_ALIASES[policy.__name__] is FACMAC_SEQUENCE_POLICIES[kind]
    with pytest.raises(TypeError, match="n_heads"):
        MADDPG("LstmPolicy", make_vec_env(spread, seed=0), policy_kwargs={"n_heads": 2})
    with pytest.raises(TypeError, match="ff_dim"):
        MADDPG("AttentionPolicy", make_vec_env(spread, seed=0), policy_kwargs={"ff_dim": 16})


def _as_saved_before_the_package(new, old, policy: str, former_module: str | None, unread: dict) -> None:
    """
    Rewrite a zip as the code before ``common/sequence/`` wrote it: the policy class named by the module it lived in,
    hyperparameters of other kinds in ``policy_kwargs`` (every kind took them all), and the LSTM's parameters under
    the wrapper it sat in (``actor.extractor.lstm.*``).
    """
    import base64
    import io
    import json
    import zipfile

    with zipfile.ZipFile(new) as source, zipfile.ZipFile(old, "w") as target:
        for name in source.namelist():
            content = source.read(name)
            if name == "data":
                data = json.loads(content)
                if former_module is not None:  # a pickle of the class by reference, as cloudpickle wrote it
                    reference = f"c{former_module}\n{policy}\n.".encode()
                    data["policy_class"][":serialized:"] = base64.b64encode(reference).decode()
                    data["policy_class"]["__module__"] = former_module
                data["policy_kwargs"].update(unread)
                content = json.dumps(data).encode()
            elif name == "policy.pth" and policy == "LstmPolicy":
                state = th.load(io.BytesIO(content))
                state = {key.replace("extractor.", "extractor.lstm.", 1): value for key, value in state.items()}
                buffer = io.BytesIO()
                th.save(state, buffer)
                content = buffer.getvalue()
            target.writestr(name, content)


@pytest.mark.parametrize(
    "algo, policy, former_module, unread",
    [
        (MADDPG, "LstmPolicy", "sb3_marl.common.sequence_policies", {"n_heads": 2}),
        (MADDPG, "GruPolicy", "sb3_marl.common.gru", {}),
        (MADDPG, "AttentionPolicy", "sb3_marl.common.sequence_policies", {"ff_dim": 16, "n_layers": 2}),
        (FACMAC, "LstmPolicy", None, {"dropout": 0.0}),  # FACMAC's classes stayed where they were
    ],
)
def test_models_saved_before_the_sequence_package_load(tmp_path, algo, policy, former_module, unread):
    env = make_vec_env(team_spread, n_copies=2, seed=0)
    model = algo(policy, env, seq_len=3, seed=0, **for_policy(policy, SEQ_TINY)).learn(120)
    obs = env.reset()
    expected, state = model.predict(obs, deterministic=True)
    expected_next, _ = model.predict(obs, state=state, deterministic=True)
    model.save(tmp_path / "model")
    _as_saved_before_the_package(tmp_path / "model.zip", tmp_path / "old.zip", policy, former_module, unread)
    if unread:
        with pytest.warns(UserWarning, match=f"policy_kwargs hold {', '.join(sorted(unread))}"):
            loaded = algo.load(tmp_path / "old.zip", env=env)
    else:
        loaded = algo.load(tmp_path / "old.zip", env=env)
    assert type(loaded.policy) is type(model.policy)
    actions, state = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actions, expected)
    np.testing.assert_array_equal(loaded.predict(obs, state=state, deterministic=True)[0], expected_next)
    loaded.learn(60, reset_num_timesteps=False)
