"""The paper's rows as targets: when a cell meets the paper, and the seeds of one recipe taken together.

A cell **meets** the paper when the upper end of its Wilson 95% interval is at or above the paper's value, a paper
value of 100% counting as 99% (:func:`bar`): 1000 episodes cannot tell 98.6% from the paper's rounded 100%.
:func:`seed_targets` judges one seed (what ``make scratch-check`` prints); :func:`iqm` aggregates seeds as the
field's evaluation guides do (Agarwal et al. 2021): the interquartile mean with a stratified bootstrap 95% interval
across seeds, the numbers of the ``rliable`` package's, computed at once (see :func:`iqm`).
"""

from __future__ import annotations

import functools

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
    interval across the seeds: ``{"iqm", "ci95", "worst", "seeds"}``. One seed gives its own value and no interval.

    The numbers are ``rliable``'s (1.2: ``library.get_interval_estimates`` of ``metrics.aggregate_iqm``, ``reps``
    resamples, the percentile interval, numpy's global generator seeded with :data:`BOOTSTRAP_SEED` before each call),
    bit for bit (``tests/test_report.py``), computed at once: its resamples of ``S`` seeds are the same index draws
    for every row (:func:`bootstrap_indices`, drawn once a process), and their ``reps`` trimmed means are one sort of
    a ``[reps, S]`` array instead of ``reps`` calls of scipy's ``trim_mean``.
    """
    values = np.asarray(values, np.float64).reshape(-1)
    out = dict(seeds=int(values.size), worst=float(values.min()))
    if values.size < 2:
        return dict(out, iqm=float(values[0]), ci95=None)
    boot = _trimmed_means(values[bootstrap_indices(values.size, reps)])  # [reps]
    alpha = (1.0 - 0.95) / 2  # as arch's conf_int computes its percentiles, for rliable's 95% interval
    low, high = np.percentile(boot, [100 * alpha, 100 * (1.0 - alpha)])
    return dict(out, iqm=float(_trimmed_means(values[None])[0]), ci95=[float(low), float(high)])


@functools.lru_cache(maxsize=None)
def bootstrap_indices(seeds: int, reps: int = BOOTSTRAP_REPS) -> np.ndarray:
    """The stratified bootstrap's resamples of ``seeds`` runs of one task, ``[reps, seeds]`` indices: rliable's
    ``StratifiedBootstrap.update_indices`` draws (``np.random.choice(seeds, (seeds, 1))``, one a resample) from a
    generator seeded with :data:`BOOTSTRAP_SEED` (read-only; the global generator is not touched)."""
    state = np.random.RandomState(BOOTSTRAP_SEED)
    drawn = np.stack([state.choice(seeds, (seeds, 1), replace=True)[:, 0] for _ in range(reps)])
    drawn.setflags(write=False)
    return drawn


def _trimmed_means(samples) -> np.ndarray:
    """``scipy.stats.trim_mean(row, 0.25)`` (rliable's ``aggregate_iqm``) of each row of ``samples [R, S]``: ``[R]``,
    the same sums in the same order (the middle of each row as scipy's ``np.partition`` leaves it, added in order)."""
    n = samples.shape[1]
    cut = int(0.25 * n)
    parted = np.partition(np.ascontiguousarray(samples), (cut, n - cut - 1), axis=1)
    return np.mean(np.ascontiguousarray(parted[:, cut:n - cut]), axis=1)
