"""The table of docs/search.md from the study's search.json files (experiments/search_study.sh):

    python experiments/search_table.py docs/data/search_*.json
"""

import json
import sys

from mjxgrasp.grasp.params import NAMES


def row(path: str) -> str:
    d = json.load(open(path))
    h, c = d["holdout"], d["config"]
    case = f"{d['hand']} {c['grasp_strategy']}, {d['object']}"
    fric = f"mu {c['friction']:g}, spin {c['torsional_friction'] if c['torsional_friction'] is not None else 'paper'}"
    cell = lambda r: f"{r['successes']}/{r['n']} [{100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f}%]"  # noqa: E731
    moved = ", ".join(f"{n} {1000 * d['default'][n]:.1f}->{1000 * d['best'][n]:.1f}"
                      for n in NAMES if n in d["names"]
                      and abs(d["best"][n] - d["default"][n]) >= 0.003)
    return (f"| {case} | {fric}, {c['object_mass']:g} kg | {cell(h['default'])} | "
            f"{cell(h['best'])} | {h['paired']['p_value']:.2g} | {d['rollouts']} | "
            f"{d['wall_time_s'] / 60:.1f} min | {moved or '-'} |")


if __name__ == "__main__":
    print("| case | contact, mass | default held (held-out) | searched held (held-out) | "
          "McNemar p | rollouts | wall time | moved by >= 3 mm (mm) |")
    print("|---|---|---|---|---|---|---|---|")
    for p in sys.argv[1:]:
        print(row(p))
