import numpy as np
import pytest
from conftest import ALGOS, TINY, discrete_spread, discrete_tag, spread, tag

from sb3_marl.envs import make_vec_env


def _train(algo, env_fn, seed, n_envs):
    model = algo("MlpPolicy", make_vec_env(env_fn, n_copies=n_envs), seed=seed, **TINY)
    model.learn(200)
    return [p.detach().numpy().copy() for p in model.policy.parameters()]


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("env_fn,n_envs", [(spread, 1), (tag, 2), (discrete_spread, 1), (discrete_tag, 2)])
def test_seed_reproduces(algo, env_fn, n_envs):
    first, again, other = (_train(algo, env_fn, seed, n_envs) for seed in (3, 3, 4))
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.allclose(a, c) for a, c in zip(first, other, strict=True))
