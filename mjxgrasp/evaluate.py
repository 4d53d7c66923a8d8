"""python -m mjxgrasp.evaluate: judge grasps that other generators made (DexGraspBench,
DexGraspNet files) on a floating hand with the field's force-closure test, into a results folder.

    python -m mjxgrasp.evaluate graspdata/ --hand right_hand.xml --out results/bench
    python -m mjxgrasp.evaluate graspdata/ --hand right_hand.xml --seeds 8 --protocol lift
    python -m mjxgrasp.evaluate graspdata/ --hand right_hand.xml --out results/bench --resume

The folder gets results.csv (one row per grasp; columns in mjxgrasp/report/poses.py),
summary.json (config, versions, device, timing, success per object and scale with 95% Wilson
intervals, failure causes, pose check) and figures/ (mjxgrasp/viz/pose_plots.py). Grasps are
evaluated in chunks, each saved in DIR/chunks/ as it finishes (the sweep's results store);
--resume evaluates only the grasps missing from them. The options: mjxgrasp/study/poses_cli.py;
the loop: mjxgrasp/study/poses.py (evaluate_folder, for library use); one call of the core:
mjxgrasp.batch.poses.evaluate_poses.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from mjxgrasp.study.poses import cli
from mjxgrasp.sweep import sigterm_as_interrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of python -m mjxgrasp.evaluate; returns the exit status (2: bad arguments or
    inputs, 130: interrupted by Ctrl-C or SIGTERM, the results saved so far kept)."""
    with sigterm_as_interrupt():
        return cli(argv)


if __name__ == "__main__":
    sys.exit(main())
