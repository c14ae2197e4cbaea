"""The reproduction report: Tables 3-5 and Figures 17-23 of the paper, ours beside the paper's, and beyond.

``packhunt reproduce`` (``make reproduce``) evaluates the shipped checkpoints (no training) and writes
``results/REPORT.md`` with its images beside it. Every number in the report is computed by this run;
the paper's numbers are the constants of :mod:`packhunt.app.paper`, copied from its Tables 3-5 and §4.3.

``packhunt reproduce --checkpoint PATH`` (:attr:`ReportConfig.runs`) adds your own runs as rows of Tables 3-5, on the
same episodes, in both modes and always in the paper's world; a run trained in another world (its checkpoint's
EnvParams overrides, :attr:`packhunt.train.config.TrainConfig.env`) is labelled with the fields that differ and
gets no margin to the paper. ``report.json`` holds every table's cells, the same cells in one flat list (``cells``:
each named by its table, policy, mode, seed index, groups and a_max, :data:`JOIN_KEYS`), the targets met or missed
(``targets``) and, under ``runs``, what each of yours is.

The package, by responsibility: :mod:`.config` (:class:`ReportConfig`, the run folders, modes and labels),
:mod:`.cells` (the evaluations), :mod:`.targets` (margins and verdicts), :mod:`.markdown` (REPORT.md and
report.json), :mod:`.demo` (Figures 20-23) and :mod:`.figures` (Figures 17-19, the scale plot); here
:func:`build_report` runs them in order.
"""

from __future__ import annotations

import time
from pathlib import Path

from packhunt.app.paper import PAPER_TABLE4, PAPER_TABLE5
from packhunt.frontends.report.cells import (JOIN_KEYS, backup_ablation, beyond_teacher, off_table, report_cells,
                                             run_margins, scale_study, scale_t_max, success_vs_accel, table3, user_runs)
from packhunt.frontends.report.config import FLAGSHIP, REPORT_MODES, ReportConfig, compared, mode_label
from packhunt.frontends.report.demo import demos
from packhunt.frontends.report.figures import (figure17_facts, figure17_heldout_facts, plot_scale_figure,
                                               plot_table_figure)
from packhunt.frontends.report.markdown import write_report
from packhunt.frontends.report.seeds import seed_aggregates
from packhunt.frontends.report.targets import verdict
from packhunt.train.metrics import EPISODES, METRICS
from packhunt.viz.training import plot_figure17_heldout

__all__ = ["JOIN_KEYS", "PAPER_TABLE4", "PAPER_TABLE5", "ReportConfig", "build_report", "mode_label", "report_cells",
           "scale_t_max", "user_runs", "verdict"]


class _Stages:
    """Times each stage and prints it as it ends."""

    def __init__(self, echo):
        self.echo, self.times, self.t0 = echo, {}, time.perf_counter()

    def run(self, name, fn, *args, **kwargs):
        start = time.perf_counter()
        result = fn(*args, **kwargs)
        self.times[name] = time.perf_counter() - start
        self.echo(f"[{time.perf_counter() - self.t0:6.1f} s] {name}: {self.times[name]:.1f} s")
        return result


def build_report(cfg: ReportConfig, echo=print, command: str = "packhunt reproduce") -> Path:
    """Run every stage and write ``cfg.out/REPORT.md``; returns its path."""
    cfg = cfg.validate()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    stages = _Stages(echo)
    data = {"runs": user_runs(cfg)}
    data["table4"] = stages.run("Table 4 (group sweep)", success_vs_accel, cfg, "group", 1, data["runs"])
    # Table 3's cells at 0.45 that Table 4 holds are taken from it (the same policies, modes and episodes).
    data["table3"] = stages.run("Table 3 (both spaces, every seed)", table3, cfg, data["runs"], data["table4"])
    data["table5"] = stages.run("Table 5 (swarm sweep)", success_vs_accel, cfg, "swarm", 3, data["runs"])
    for run in data["runs"]:
        run["margin_points"] = run_margins(run, data)
    data["seeds"] = stages.run("the seeds' IQM (bootstrap)", seed_aggregates, data, REPORT_MODES)

    def figures():
        plot_table_figure(compared(data["table4"]), PAPER_TABLE4, out / "fig18_group_success.png",
                          "Figure 18: attack group of 4 vs the enemy's acceleration (learned: sampled)")
        plot_table_figure(compared(data["table5"]), PAPER_TABLE5, out / "fig19_swarm_success.png",
                          "Figure 19: swarm of 12 (3 groups) vs the enemy's acceleration (learned: sampled)")
        folders = {"bio-inspired": Path(cfg.bio_scratch), "original": Path(cfg.original_scratch)}
        runs = {label: folder / EPISODES for label, folder in folders.items()}
        metrics = {label: folder / METRICS for label, folder in folders.items()}
        plot_figure17_heldout(metrics, runs, out / "fig17_training.png")
        data["figure17"] = dict(figure17_facts(runs), heldout=figure17_heldout_facts(metrics))

    stages.run("Figures 17-19", figures)
    if not cfg.tables_only:
        _beyond_the_tables(cfg, out, data, stages)
    path = write_report(out, cfg, data, stages.times, command)
    echo(f"wrote {path} ({sum(stages.times.values()):.1f} s)")
    return path


def _beyond_the_tables(cfg: ReportConfig, out: Path, data: dict, stages: _Stages) -> None:
    """The stages after Tables 3-5 and Figures 17-19, into ``data``."""
    data["beyond_teacher"] = stages.run("the flagship run's stages vs its teacher", beyond_teacher, cfg,
                                        data["table4"], data["table5"])
    data["off_table"] = stages.run("off the table (swarm, faster enemies)", off_table, cfg)
    data["demos"] = stages.run("Figures 20-23 and GIFs", demos, cfg, out, cfg.bio, cfg.bio)
    data["scale"] = stages.run("scale study", scale_study, cfg, cfg.bio)
    stages.run("scale plot", plot_scale_figure, data["scale"], out / "scale.png")
    data["backups"] = stages.run("backup ablation", backup_ablation, cfg, cfg.bio,
                                 data["table5"][mode_label(FLAGSHIP, "greedy")])
