"""A worker process of impl c on the pose path (sim/c_pose_pool.py), run as a script:
`python .../mjxgrasp/sim/c_worker.py`. It imports MuJoCo, numpy and the modules that step and
judge a world (sim/c_worlds.py, metrics/fc.py, metrics/thresholds.py, and config.py and
errors.py under them), not JAX: the packages mjxgrasp, mjxgrasp.sim and mjxgrasp.metrics are
stand-ins whose __path__ is the real folder, so their __init__ (which imports JAX) never runs.

Messages are pickles, one reply each, over stdin and a copy of the original stdout (fd 1 itself
goes to stderr, since MuJoCo prints its warnings there):
    ("model", gid, MjModel, group constants, (trans m, angle degrees))  keep a group's model
    ("world", gid, world inputs)       -> ("ok", c_worlds.run_world's dict)
    ("modules",)                       -> ("ok", the names of the modules imported here)
    None                               ends the worker
A message that fails gets ("error", its traceback).
"""

import os
import pickle
import sys
import traceback
import types

PACKAGES = ("mjxgrasp", "mjxgrasp.sim", "mjxgrasp.metrics")


def stand_in_packages(root: str) -> None:
    """Empty packages for PACKAGES whose modules are found in the folder `root` (mjxgrasp/)."""
    for name in PACKAGES:
        if name not in sys.modules:
            mod = types.ModuleType(name)
            mod.__path__ = [os.path.join(root, *name.split(".")[1:])]
            sys.modules[name] = mod


def serve(inp, out) -> None:
    """Answer the messages on inp (a binary stream) on out until None or the end of inp."""
    import mujoco  # noqa: PLC0415

    from mjxgrasp.metrics import fc  # noqa: PLC0415
    from mjxgrasp.sim import c_worlds  # noqa: PLC0415

    groups = {}
    while True:
        try:
            msg = pickle.load(inp)
        except EOFError:
            return
        if msg is None:
            return
        try:
            if msg[0] == "model":
                _, gid, m, g, (trans, angle) = msg
                holds = lambda r, p, t=trans, a=angle: bool(fc.holds(r, p, t, a))  # noqa: E731
                groups[gid] = (m, mujoco.MjData(m), mujoco.MjData(m), g, holds)
                reply = ("ok", None)
            elif msg[0] == "world":
                m, d, e, g, holds = groups[msg[1]]
                reply = ("ok", c_worlds.run_world(m, d, e, msg[2], g, holds))
            elif msg[0] == "modules":
                reply = ("ok", sorted(sys.modules))
            else:
                reply = ("error", f"unknown message {msg[0]!r}")
        except Exception:  # noqa: BLE001
            reply = ("error", traceback.format_exc())
        pickle.dump(reply, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()


def main() -> None:
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != here]
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    stand_in_packages(os.path.dirname(here))
    serve(sys.stdin.buffer, out)


if __name__ == "__main__":
    main()
