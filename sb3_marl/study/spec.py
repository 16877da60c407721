"""Studies as data: a study file names its cells, seeds, budget, evaluation protocol and the claims it tests.

A study file (YAML)::

    name: fig4
    description: ...
    seeds: [0, 1, 2]
    budget: {n_timesteps: 2000000, learning_starts: 100000}
    evaluation: {freq: 1000, episodes: 10}
    checkpoint_freq: 50000                  # optional (default: the zoo's)
    cells:                                  # one rl-zoo run per cell and seed
      - {algo: maddpg, env: predator-prey}
      - {algo: maddpg_lstm, env: predator-prey, params: {seq_len: 5}, label: lstm5}
      - {algo: facmac, env: predator-prey, conf: reference, label: facmac_ref}
      - {algo: maddpg, env: predator-prey, results: ../fig4-300000}   # another study's runs, read in place
    claims:
      - {id: f1-maddpg, finding: 1, text: "...", x: maddpg, y: iddpg, env: predator-prey}
      - {id: f3, finding: 3, text: "...", type: trend, x: maddpg_l, y: maddpg, envs: [spread-3a, spread-6a, spread-9a]}

A cell's ``label`` (default: its algorithm name) names it in claims and reports; ``params`` are ``-params``
overrides of the algorithm's hyperparameter file, and ``conf`` the zoo's ``-conf``: a shipped hyperparameter set
(``reference``) or a file, instead of the paper's tables. A cell with ``results`` (a folder relative to this study's,
e.g. ``../fig4-300000``) is not trained here: its runs are read in place from that study's folder, whose budget and
protocol must be this study's. A ``compare`` claim (the default type) says that ``x`` scores
higher than ``y`` on ``env`` (``direction: "<"`` for lower); a ``trend`` claim says that ``x``'s advantage over ``y``
grows along ``envs``.
"""

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

STUDIES_DIR = Path(__file__).parent / "studies"


@dataclass(frozen=True)
class Cell:
    """One algorithm (with its overrides) on one env, trained once per seed."""

    label: str
    algo: str
    env: str
    params: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    #: the zoo's ``-conf``: a shipped hyperparameter set or a file (None: the paper's tables)
    conf: str | None = None
    #: another study's folder, relative to this study's, whose runs of this cell are read in place (None: trained here)
    results: str | None = None

    @property
    def key(self) -> str:
        """The cell's name: ``<label>/<env>``."""
        return f"{self.label}/{self.env}"


@dataclass(frozen=True)
class Claim:
    """A comparison the report decides: ``x`` better than ``y`` (``compare``), or by more along ``envs`` (``trend``)."""

    id: str
    text: str
    x: str
    y: str
    envs: tuple[str, ...]
    type: str = "compare"
    direction: str = ">"
    finding: int | None = None


@dataclass(frozen=True)
class Study:
    """A study: cells times seeds at one budget, the evaluation protocol, and the claims."""

    name: str
    description: str
    cells: tuple[Cell, ...]
    seeds: tuple[int, ...]
    n_timesteps: int
    learning_starts: int
    eval_freq: int
    eval_episodes: int
    claims: tuple[Claim, ...]
    checkpoint_freq: int | None = None

    def with_budget(
        self,
        seeds: list[int] | None = None,
        n_timesteps: int | None = None,
        learning_starts: int | None = None,
        eval_freq: int | None = None,
        eval_episodes: int | None = None,
    ) -> "Study":
        """The study at a reduced (or other) budget and evaluation protocol: the report states the one it saw."""
        return replace(
            self,
            seeds=tuple(seeds) if seeds is not None else self.seeds,
            n_timesteps=n_timesteps if n_timesteps is not None else self.n_timesteps,
            learning_starts=learning_starts if learning_starts is not None else self.learning_starts,
            eval_freq=eval_freq if eval_freq is not None else self.eval_freq,
            eval_episodes=eval_episodes if eval_episodes is not None else self.eval_episodes,
        )

    def with_cells(self, selection: list[str] | None = None) -> "Study":
        """
        The study restricted to some of its cells, with the claims that these cells decide (the others need runs
        that the selection leaves out). Its results share the full study's folder: the cells are not part of the
        budget.

        :param selection: cells as ``label`` (on every env it has) or ``label/env``; None: every cell
        :return: the study with those cells
        """
        if selection is None:
            return self
        chosen: list[Cell] = []
        for selector in selection:
            matches = [cell for cell in self.cells if selector in (cell.label, cell.key)]
            if not matches:
                raise ValueError(
                    f"The study {self.name!r} has no cell {selector!r}; its cells are {[cell.key for cell in self.cells]} "
                    "(select them as label or label/env)."
                )
            chosen += [cell for cell in matches if cell not in chosen]
        keys = {cell.key for cell in chosen}
        claims = tuple(
            claim
            for claim in self.claims
            if all(f"{label}/{env}" in keys for label in (claim.x, claim.y) for env in claim.envs)
        )
        return replace(self, cells=tuple(cell for cell in self.cells if cell in chosen), claims=claims)

    def cell(self, label: str, env: str) -> Cell:
        for cell in self.cells:
            if cell.label == label and cell.env == env:
                return cell
        raise KeyError(f"The study {self.name!r} has no cell {label!r} on {env!r}.")

    @property
    def budget(self) -> dict[str, Any]:
        """What a result depends on besides the cells: recorded with the results, stated by the report."""
        return {
            "n_timesteps": self.n_timesteps,
            "learning_starts": self.learning_starts,
            "seeds": list(self.seeds),
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
        }


def _require(data: dict[str, Any], key: str, where: str) -> Any:
    if key not in data:
        raise ValueError(f"{where} needs {key!r}.")
    return data[key]


def parse_study(data: dict[str, Any], source: str = "the study") -> Study:
    """
    Check and build a study from its parsed YAML.

    :param data: the file's content
    :param source: where it came from, for error messages
    :return: the study
    """
    unknown = set(data) - {"name", "description", "seeds", "budget", "evaluation", "cells", "claims", "checkpoint_freq"}
    if unknown:
        raise ValueError(f"{source}: unknown keys {sorted(unknown)}.")
    budget = _require(data, "budget", source)
    evaluation = data.get("evaluation", {})
    cells = []
    for i, entry in enumerate(_require(data, "cells", source)):
        algo, env = _require(entry, "algo", f"{source}, cell {i}"), _require(entry, "env", f"{source}, cell {i}")
        unknown = set(entry) - {"algo", "env", "label", "params", "conf", "results"}
        if unknown:
            raise ValueError(f"{source}, cell {i}: unknown keys {sorted(unknown)}.")
        conf, results = entry.get("conf"), entry.get("results")
        params = dict(entry.get("params") or {})
        cells.append(
            Cell(
                str(entry.get("label", algo)),
                str(algo),
                str(env),
                params,
                None if conf is None else str(conf),
                None if results is None else str(results),
            )
        )
    keys = [cell.key for cell in cells]
    if len(set(keys)) != len(keys):
        raise ValueError(f"{source}: two cells share a label on one env: {sorted({k for k in keys if keys.count(k) > 1})}.")
    claims = []
    for i, entry in enumerate(data.get("claims") or []):
        where = f"{source}, claim {entry.get('id', i)}"
        kind = entry.get("type", "compare")
        if kind not in ("compare", "trend"):
            raise ValueError(f"{where}: type must be 'compare' or 'trend', got {kind!r}.")
        envs = tuple(entry["envs"]) if "envs" in entry else (str(_require(entry, "env", where)),)
        if kind == "trend" and len(envs) < 2:
            raise ValueError(f"{where}: a trend needs at least two envs.")
        claim = Claim(
            id=str(_require(entry, "id", where)),
            text=str(entry.get("text", "")),
            x=str(_require(entry, "x", where)),
            y=str(_require(entry, "y", where)),
            envs=envs,
            type=kind,
            direction=str(entry.get("direction", ">")),
            finding=entry.get("finding"),
        )
        if claim.direction not in (">", "<"):
            raise ValueError(f"{where}: direction must be '>' or '<', got {claim.direction!r}.")
        for label in (claim.x, claim.y):
            for env in envs:
                if f"{label}/{env}" not in keys:
                    raise ValueError(f"{where}: no cell {label!r} on {env!r} to compare.")
        claims.append(claim)
    seeds = tuple(int(seed) for seed in _require(data, "seeds", source))
    if not seeds:
        raise ValueError(f"{source}: at least one seed is needed.")
    return Study(
        name=str(_require(data, "name", source)),
        description=str(data.get("description", "")),
        cells=tuple(cells),
        seeds=seeds,
        n_timesteps=int(_require(budget, "n_timesteps", f"{source}, budget")),
        learning_starts=int(_require(budget, "learning_starts", f"{source}, budget")),
        eval_freq=int(evaluation.get("freq", 1000)),
        eval_episodes=int(evaluation.get("episodes", 10)),
        claims=tuple(claims),
        checkpoint_freq=data.get("checkpoint_freq"),
    )


def shipped_studies() -> list[str]:
    """The names of the studies shipped with the package (one per paper figure)."""
    return sorted(path.stem for path in STUDIES_DIR.glob("*.yml"))


def load_study(name_or_path: str) -> Study:
    """
    :param name_or_path: a shipped study's name (e.g. ``"fig4"``) or a study file's path
    :return: the study
    """
    path = Path(name_or_path)
    if not path.is_file():
        path = STUDIES_DIR / f"{name_or_path}.yml"
    if not path.is_file():
        raise ValueError(f"No study file {name_or_path!r}: give a path, or one of the shipped studies {shipped_studies()}.")
    with open(path) as file:
        return parse_study(yaml.safe_load(file), os.fspath(path))
