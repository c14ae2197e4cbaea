"""The paper's rows as targets: when a cell meets the paper, and the seeds of one recipe taken together.

A cell **meets** the paper when the upper end of its Wilson 95% interval is at or above the paper's value, a paper
value of 100% counting as 99% (:func:`bar`): 1000 episodes cannot tell 98.6% from the paper's rounded 100%.
:func:`seed_targets` judges one seed (what ``make scratch-check`` prints); :func:`iqm` aggregates seeds as the
field's evaluation guides do (Agarwal et al. 2021): the interquartile mean with a stratified bootstrap 95% interval
across seeds, computed by the ``rliable`` package.
"""

from __future__ import annotations

import warnings

import numpy as np

from packhunt.app.paper import PAPER_TABLE3, PAPER_TABLE4, PAPER_TABLE5

FULL_ROW = 0.99
"""what a paper row of 100% asks of a cell."""
BOOTSTRAP_REPS = 2000
"""the stratified bootstrap's resamples of the seeds."""
BOOTSTRAP_SEED = 0
"""its random state: the same seeds' values give the same interval, bit for bit."""


def bar(paper_value: float) -> float:
    """The success a cell must reach to meet ``paper_value``: the value itself, or :data:`FULL_ROW` for 100%."""
    return FULL_ROW if paper_value >= 1.0 else float(paper_value)


def meets(cell: dict, paper_value: float) -> bool:
    """The upper end of the cell's Wilson 95% interval at or above :func:`bar` of ``paper_value``."""
    return cell["ci95"][1] >= bar(paper_value)


def margin(cell: dict, paper_value: float) -> float:
    """The upper end of the cell's interval minus the bar, in points (>= 0: met)."""
    return 100.0 * (cell["ci95"][1] - bar(paper_value))


def seed_targets(space: str, group: list[dict], swarm: list[dict]) -> list[dict]:
    """One seed's per-cell verdicts against the paper: Table 3 (the group at 0.45 against ``PAPER_TABLE3[space]``),
    then each a_max of ``group`` against Table 4 and of ``swarm`` against Table 5 (cells at a_max the paper lacks are
    skipped). Each verdict: ``table``, ``enemy_max_accel``, ``success_rate``, ``ci95``, ``paper``, ``bar``,
    ``margin_points`` and ``met``."""
    out = []

    def judge(table, cell, paper_value):
        out.append(dict(table=table, enemy_max_accel=float(cell["enemy_max_accel"]), success_rate=cell["success_rate"],
                        ci95=list(cell["ci95"]), paper=float(paper_value), bar=bar(paper_value),
                        margin_points=margin(cell, paper_value), met=meets(cell, paper_value)))

    at = {round(c["enemy_max_accel"], 4): c for c in group}
    if 0.45 in at:
        judge("table3", at[0.45], PAPER_TABLE3[space])
    for table, cells, paper in (("table4", group, PAPER_TABLE4), ("table5", swarm, PAPER_TABLE5)):
        for cell in cells:
            value = paper.get(round(cell["enemy_max_accel"], 4))
            if value is not None:
                judge(table, cell, value)
    return out


def iqm(values, reps: int = BOOTSTRAP_REPS) -> dict:
    """The interquartile mean of one row's per-seed ``values`` (success rates) and its stratified bootstrap 95%
    interval across the seeds, by ``rliable`` (imported here: it pulls in pandas and seaborn): ``{"iqm", "ci95",
    "worst", "seeds"}``. One seed gives its own value and no interval."""
    values = np.asarray(values, np.float64).reshape(-1)
    out = dict(seeds=int(values.size), worst=float(values.min()))
    if values.size < 2:
        return dict(out, iqm=float(values[0]), ci95=None)
    from rliable import library as rly
    from rliable import metrics

    scores = values.reshape(-1, 1)  # [runs, tasks]: the seeds of one cell
    # rliable 1.2's StratifiedBootstrap draws its resamples from numpy's global generator (np.random.choice), not
    # from the random_state it is given: the global state is seeded here and put back after.
    saved = np.random.get_state()
    np.random.seed(BOOTSTRAP_SEED)
    try:
        with warnings.catch_warnings():  # arch's note that RandomState is deprecated: it is what rliable passes on
            warnings.simplefilter("ignore", FutureWarning)
            point, interval = rly.get_interval_estimates({"row": scores}, lambda x: np.array([metrics.aggregate_iqm(x)]),
                                                         reps=reps, random_state=np.random.RandomState(BOOTSTRAP_SEED))
    finally:
        np.random.set_state(saved)
    low, high = interval["row"][:, 0]
    return dict(out, iqm=float(point["row"][0]), ci95=[float(low), float(high)])
