"""`python -m mjxgrasp.crosscheck`: the MuJoCo C cross-check's CLI under its first name; the
code is mjxgrasp.replay.crosscheck, whose main names are importable from here too."""

from mjxgrasp.replay.crosscheck import (  # noqa: F401 (the old import path)
    CrossCheck,
    c_verdicts,
    crosscheck,
    crosscheck_recorded,
    main,
    replay,
)

if __name__ == "__main__":
    raise SystemExit(main())
