"""Studies: the paper's comparisons as grids of rl-zoo runs, run locally, with statistics and a verdict per claim.

``python -m sb3_marl.study {run,status,report} STUDY`` (see ``python -m sb3_marl.study --help``). Needs the ``study``
extra (``rliable``).
"""

from sb3_marl.study.spec import Cell, Claim, Study, load_study, parse_study, shipped_studies

__all__ = ["Cell", "Claim", "Study", "load_study", "parse_study", "shipped_studies"]
