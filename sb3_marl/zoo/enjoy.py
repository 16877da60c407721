"""``python -m sb3_marl.enjoy``: play a run saved by ``python -m sb3_marl.train``; print, render or record it.

Finds the run as rl_zoo3's ``enjoy`` does (``-f logs/ --exp-id 0`` is the latest run, ``--load-best``,
``--load-checkpoint N``, ``--load-last-checkpoint``), rebuilds its env with the saved ``env_kwargs``, and plays
``-n`` episodes with :func:`sb3_marl.evaluate_policy` (sequence actors get their state threaded through), printing
each episode's team and per-agent returns and their means.
"""

import argparse
import importlib
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import yaml
from huggingface_sb3 import EnvironmentName
from rl_zoo3.utils import StoreDict, get_model_path, get_saved_hyperparams
from stable_baselines3.common.utils import set_random_seed

from sb3_marl.common.env_util import make_vec_env
from sb3_marl.common.evaluation import evaluate_policy
from sb3_marl.zoo import ALGOS


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", help="algorithm name", type=str, required=True, choices=list(ALGOS))
    parser.add_argument("--env", help="env id (scenario name or mpe2 id)", type=str, required=True)
    parser.add_argument("-f", "--folder", help="log folder", type=str, default="logs")
    parser.add_argument("--exp-id", help="experiment id (0: the latest)", type=int, default=0)
    parser.add_argument("-n", "--n-episodes", help="number of episodes to play", type=int, default=5)
    parser.add_argument("--load-best", action="store_true", default=False, help="load the best model from evaluation")
    parser.add_argument("--load-checkpoint", type=int, help="load the checkpoint of this many steps")
    parser.add_argument("--load-last-checkpoint", action="store_true", default=False, help="load the last checkpoint")
    parser.add_argument("--no-render", action="store_true", default=False, help="do not open a window")
    parser.add_argument(
        "--record",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="record the first env copy to a .gif or .mp4 (default: <run>/videos/<model>.gif); implies --no-render",
    )
    parser.add_argument("--fps", type=int, default=10, help="frames per second of the recording")
    parser.add_argument("--n-envs", type=int, default=1, help="number of env copies")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--device", type=str, default="auto", help="PyTorch device")
    parser.add_argument("--env-kwargs", type=str, nargs="+", action=StoreDict, help="override the env's constructor arguments")
    parser.add_argument("--verbose", type=int, default=1, help="0: print only the means")
    parser.add_argument(
        "--gym-packages", type=str, nargs="+", default=[], help="modules to import first (e.g. ones calling register_env)"
    )
    return parser


def _saved_env_kwargs(log_path: str, env_name: str) -> dict[str, Any]:
    # As rl_zoo3's enjoy: the file's env_kwargs, replaced by the command line's of the training run if any
    hyperparams, _ = get_saved_hyperparams(os.path.join(log_path, env_name), test_mode=True)
    env_kwargs = dict(hyperparams.get("env_kwargs") or {})
    args_path = os.path.join(log_path, env_name, "args.yml")
    if os.path.isfile(args_path):
        with open(args_path) as file:
            train_args = yaml.load(file, Loader=yaml.UnsafeLoader)
        if train_args.get("env_kwargs") is not None:
            env_kwargs = dict(train_args["env_kwargs"])
    return env_kwargs


def _write_video(path: str, frames: Sequence[np.ndarray], fps: int) -> None:
    import imageio.v2 as imageio

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if path.endswith(".gif"):
        imageio.mimsave(path, list(frames), duration=1000 / fps, loop=0)
    elif path.endswith(".mp4"):
        imageio.mimsave(path, list(frames), fps=fps, macro_block_size=1)
    else:
        raise ValueError(f"--record writes a .gif or an .mp4, got {path!r}.")


def enjoy(argv: list[str] | None = None) -> dict[str, Any]:
    """
    Play a saved run.

    :param argv: the command line arguments (default: ``sys.argv[1:]``)
    :return: ``{"team_returns": [...], "lengths": [...], "agent_returns": {agent: [...]}, "video": path or None}``
    """
    args = _parser().parse_args(argv)
    for module in args.gym_packages:
        importlib.import_module(module)
    if args.n_episodes < 1:
        raise ValueError(f"-n/--n-episodes must be at least 1, got {args.n_episodes}.")
    env_name = EnvironmentName(args.env)
    name_prefix, model_path, log_path = get_model_path(
        args.exp_id, args.folder, args.algo, env_name, args.load_best, args.load_checkpoint, args.load_last_checkpoint
    )
    set_random_seed(args.seed)
    env_kwargs = _saved_env_kwargs(log_path, env_name)
    env_kwargs.update(args.env_kwargs or {})
    render = args.record is None and not args.no_render
    if args.record is not None:
        env_kwargs["render_mode"] = "rgb_array"
    elif render:
        env_kwargs["render_mode"] = "human"
    env = make_vec_env(env_name.gym_id, n_copies=args.n_envs, seed=args.seed, env_kwargs=env_kwargs)
    # No replay memory is needed to act
    model = ALGOS[args.algo].load(model_path, env=env, device=args.device, buffer_size=1)
    if args.verbose > 0:
        print(f"Loaded {model_path}")

    frames: list[np.ndarray] = []

    def grab_frame(_locals: dict[str, Any], _globals: dict[str, Any]) -> None:
        frame = env.render()
        if frame is None:
            raise RuntimeError("--record needs frames, but the env's render() returned None with render_mode='rgb_array'.")
        frames.append(frame)

    team_returns, lengths, agent_returns = evaluate_policy(
        model,
        env,
        n_eval_episodes=args.n_episodes,
        deterministic=True,
        render=render,
        callback=grab_frame if args.record is not None else None,
        return_episode_rewards=True,
        return_agent_rewards=True,
    )
    env.close()
    if args.verbose > 0:
        for i, (team, length) in enumerate(zip(team_returns, lengths, strict=True)):
            agents = "  ".join(f"{agent} {values[i]:.2f}" for agent, values in agent_returns.items())
            print(f"Episode {i + 1}: team return {team:.2f}, length {length} | {agents}")
    print(f"{len(team_returns)} episodes")
    print(f"Mean team return: {np.mean(team_returns):.2f} +/- {np.std(team_returns):.2f}")
    print("Mean agent returns: " + "  ".join(f"{agent} {np.mean(values):.2f}" for agent, values in agent_returns.items()))
    print(f"Mean episode length: {np.mean(lengths):.2f}")
    video = None
    if args.record is not None:
        video = args.record or os.path.join(log_path, "videos", f"{name_prefix}.gif")
        _write_video(video, frames, args.fps)
        print(f"Recorded {len(frames)} frames to {video}")
    return {"team_returns": team_returns, "lengths": lengths, "agent_returns": agent_returns, "video": video}
