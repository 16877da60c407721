"""Optuna samplers for our algorithms, in rl_zoo3's ``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER`` form.

A sampler suggests the raw trial parameters and returns them converted to constructor arguments; the converter
alone turns a stored trial's parameters back into arguments (``--storage ... --trial-id N``).
"""

from typing import Any

import optuna

from sb3_marl.zoo import ALGOS, SEQUENCE_ALGOS

NET_ARCHS = {"small": [64, 64], "medium": [128, 128], "big": [256, 256]}


def convert_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    :param params: a trial's parameters (``net_arch`` by name)
    :return: the algorithm's constructor arguments
    """
    hyperparams = dict(params)
    if "net_arch" in hyperparams:
        hyperparams["policy_kwargs"] = {"net_arch": NET_ARCHS[hyperparams.pop("net_arch")]}
    return hyperparams


def _suggest_common(trial: optuna.Trial) -> dict[str, Any]:
    # Ranges around the paper's values (actor 1e-3, critic 1e-2, batch 32-256, tau 0.01, gamma 0.95, 0.1 / 0.1)
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 1e-2, log=True),
        "critic_learning_rate": trial.suggest_float("critic_learning_rate", 1e-4, 3e-2, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [32, 64, 128, 256]),
        "tau": trial.suggest_float("tau", 1e-3, 5e-2, log=True),
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99]),
        "epsilon": trial.suggest_float("epsilon", 0.0, 0.3),
        "noise_rate": trial.suggest_float("noise_rate", 0.01, 0.3),
        "net_arch": trial.suggest_categorical("net_arch", list(NET_ARCHS)),
    }


def sample_maddpg_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for the MLP-actor algorithms (MADDPG, MADDPG_L, IDDPG, MATD3, FACMAC).

    :param trial: the optuna trial
    :param n_actions: unused (rl_zoo3's sampler signature)
    :param n_envs: unused
    :param additional_args: unused
    :return: constructor arguments
    """
    return convert_params(_suggest_common(trial))


def sample_sequence_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Sampler for the sequence-actor variants: the MLP ranges plus the window length.

    :param trial: the optuna trial
    :param n_actions: unused (rl_zoo3's sampler signature)
    :param n_envs: unused
    :param additional_args: unused
    :return: constructor arguments
    """
    params = _suggest_common(trial)
    params["seq_len"] = trial.suggest_categorical("seq_len", [3, 5, 10, 20])
    return convert_params(params)


#: the optuna sampler of every zoo name (``ALGOS``): the sequence actors' also samples ``seq_len``
HYPERPARAMS_SAMPLER = {
    name: sample_sequence_params if name in SEQUENCE_ALGOS else sample_maddpg_params for name in ALGOS
}

HYPERPARAMS_CONVERTER = dict.fromkeys(HYPERPARAMS_SAMPLER, convert_params)
