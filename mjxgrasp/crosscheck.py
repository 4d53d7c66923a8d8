"""The old name of mjxgrasp.replay.crosscheck, kept for `python -m mjxgrasp.crosscheck` and old
imports: importing it gives that module itself (one module object: attributes and patches are
shared)."""

import sys

from mjxgrasp.replay import crosscheck as _module

if __name__ == "__main__":
    raise SystemExit(_module.main())
sys.modules[__name__] = _module
