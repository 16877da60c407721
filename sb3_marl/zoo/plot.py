"""``python -m sb3_marl.zoo.plot results.pkl -o fig.png``: save the learning curves that rl_zoo3's ``all_plots`` aggregated.

``all_plots -o results`` writes the evaluation curves of every (algorithm, folder) and env, averaged over seeds, to
``results.pkl``. rl_zoo3's ``plot_from_file`` shows them in windows but saves only its final-score plot, so on a
machine without a display this draws them to one image: one panel per env, the mean over seeds with its standard
error band, x in env steps.
"""

import argparse
import math
import pickle

from matplotlib.figure import Figure


def plot_curves(results_path: str, output: str, title: str | None = None) -> list[str]:
    """
    Draw the curves of an ``all_plots`` pickle to an image.

    :param results_path: the ``.pkl`` written by ``python -m rl_zoo3.plots.all_plots ... -o <name>``
    :param output: the image file (its extension picks the format)
    :param title: a title over the panels
    :return: the envs drawn, in panel order
    """
    with open(results_path, "rb") as file:
        results = pickle.load(file)
    envs = [env for env in results if env != "results_table"]
    if not envs:
        raise ValueError(f"{results_path} holds no curves; was it written by rl_zoo3's all_plots -o?")
    columns = min(3, len(envs))
    rows = math.ceil(len(envs) / columns)
    # A bare Figure needs no pyplot backend (no display, no global state)
    figure = Figure(figsize=(5 * columns, 3.8 * rows))
    axes = figure.subplots(rows, columns, squeeze=False)
    for ax, env in zip(axes.flat, envs, strict=False):
        for key, curve in results[env].items():
            mean, error = curve["mean"], curve["std_error"]
            ax.plot(curve["timesteps"], mean, label=key, linewidth=2)
            ax.fill_between(curve["timesteps"], mean - error, mean + error, alpha=0.25)
        ax.set_title(env)
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation team return")
        ax.legend(fontsize=8)
    for ax in axes.flat[len(envs) :]:
        ax.axis("off")
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    return envs


def main(argv: list[str] | None = None) -> None:
    """Parse the command line (``argv``, default ``sys.argv``) and save the figure it asks for."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", help="the .pkl written by rl_zoo3's all_plots -o")
    parser.add_argument("-o", "--output", required=True, help="image file to write (.png, .svg, .pdf)")
    parser.add_argument("--title", default=None, help="title over the panels")
    args = parser.parse_args(argv)
    envs = plot_curves(args.results, args.output, args.title)
    print(f"Wrote {args.output}: {', '.join(envs)}")


if __name__ == "__main__":
    main()
