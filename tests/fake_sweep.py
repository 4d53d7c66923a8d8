"""Subprocess of the tests: `python -m mjxgrasp.sweep ARGS` with tests/fakes.py's fake_evaluate in
place of the physics, so that the CLI's process handling (jax.distributed over 127.0.0.1, parts,
barriers, merge) runs for real in separate processes without compiling a rollout.

    python tests/fake_sweep.py ARGS...
"""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from fakes import fake_evaluate  # noqa: E402

from mjxgrasp.study import run as study  # noqa: E402

from mjxgrasp import sweep

if __name__ == "__main__":
    study._evaluate = fake_evaluate
    sys.exit(sweep.main(sys.argv[1:]))
