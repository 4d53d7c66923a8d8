"""`python -m mjxgrasp.render`: the rollout pictures' CLI under its first name; the code is
mjxgrasp.viz.render, whose main names are importable from here too."""

from mjxgrasp.viz.render import (  # noqa: F401 (the old import path)
    Replay,
    render_rollouts,
    render_study,
    replay_rollouts,
    main,
)

if __name__ == "__main__":
    raise SystemExit(main())
