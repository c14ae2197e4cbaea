"""A robust screen's cells: each run folder's policy, sampled, in the paper's world and at the robustness report's
combined setting, in the group and the swarm of 12, at a_max 0.45 and 0.75 (the cells of issue 35's targets, as
``make robustness`` plays them: :func:`packhunt.app.robustness.player_cells`).

    .venv/bin/python benchmarks/robust_screen.py R4=runs/robust4/bio-robust-s10 --episodes 1000
    .venv/bin/python benchmarks/robust_screen.py E=runs/E-bio-s10 --filter 8,0.6     # deciding on an estimate

``--filter P,V`` adds ``position_filter = P`` and ``velocity_filter = V`` (decision W14) to every policy's own world;
``LABEL=FOLDER@N`` plays seed index N of a folder.
"""

from __future__ import annotations

import argparse
import json
import time

from packhunt.app.robustness import learned_player, player_cells, sensing_rows
from packhunt.io import atomic_write_text
from packhunt.params import COMBINED


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+", metavar="LABEL=FOLDER[@N]")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--filter", default=None, metavar="P,V", help="the estimator's time constants [s]")
    ap.add_argument("--json", default=None, help="write every cell here")
    args = ap.parse_args(argv)
    rows = sensing_rows([{}, COMBINED])
    cells = []
    for spec in args.policies:
        label, folder = spec.split("=", 1)
        folder, _, index = folder.partition("@")
        world = dict(zip(("position_filter", "velocity_filter"), map(float, args.filter.split(",")))) \
            if args.filter else {}
        player = learned_player(folder, "sampled", int(index or 0), label, world)
        for scenario, groups in (("group", 1), ("swarm", 3)):
            start = time.time()
            got = player_cells(player, scenario, (0.45, 0.75), rows, 0, args.episodes, groups)
            cells += got
            shown = ", ".join(f"{c['enemy_max_accel']:g} {'combined' if c['message_loss'] else 'paper'} "
                              f"{100 * c['success_rate']:.1f}%" for c in got)
            print(f"{label} {scenario}: {shown} ({time.time() - start:.0f} s)", flush=True)
    if args.json:
        atomic_write_text(args.json, json.dumps(cells, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
