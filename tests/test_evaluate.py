"""evaluate_grasp end to end on the CPU: the physical verdicts, the paper's metrics, input checks.

On the CPU every call runs as calls of 8 worlds, so one compiled function per protocol serves the
session (evaluate_grasp pads batches to bucket sizes; friction, mass and record_trajectory are
traced; record_rollouts runs the same program on the CPU). An 8-world execution costs 30-80 s on
2 cores, so the tests read the shared batches of tests/batches.py (`nominal`: 16 seeds of the
cracker box in one call; `mixed`: boxes the hand holds, cannot span, or holds with a missed IK
tolerance; `heavy`: a box too heavy to lift), which other modules read too.
"""

import numpy as np
import pytest
from batches import MIXED, NOMINAL, QUICK, THICK

import mjxgrasp as mg


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


def run(scene, sizes, seeds, **cfg):
    res = mg.evaluate_grasp(scene, np.asarray(sizes), np.asarray(seeds), mg.GraspConfig(**cfg))
    return res.to_numpy()


@pytest.fixture(scope="module")
def nominal(batches):
    return batches("nominal")["res"]


@pytest.fixture(scope="module")
def mixed(batches):
    b = batches("mixed")
    return b["sizes"], b["res"]


def test_nominal_box_is_lifted_and_held(nominal):
    assert nominal["success"].sum() >= 15, nominal["success"]  # >= 95% of 16: at most one drop
    assert nominal["lift_passed"].sum() >= 15
    assert not nominal["diverged"].any()
    assert (nominal["contact_count"] >= 4).mean() >= 0.95
    assert np.all(nominal["object_rise"][nominal["success"]] > 0.08)  # it really left the table
    assert np.all(nominal["max_displacement"][nominal["success"]] <= 0.02)


def test_nominal_fingertip_accuracy_and_efficiency(nominal):
    err = nominal["fingertip_error"]  # (16, 5), m
    eff = nominal["movement_efficiency"]
    assert np.all(err < 0.010), err.max(axis=0)
    assert np.all(eff.mean(axis=0) >= 0.95), eff.mean(axis=0)
    assert nominal["reach_success"].all()
    assert nominal["ik_converged"].all()
    assert np.all(nominal["total_movement"] > 0.005)  # the fingers did move


def test_paper_normal_sum_rejects_the_holding_grasp(nominal):
    # Four fingers on one face and the thumb on the other: unit normals sum to about 3, so
    # the paper's Algorithm 1 rejects a grasp that holds (reported, not required, under "lift").
    assert np.all(nominal["normal_sum_norm"] > 2.0)
    assert not nominal["grasp_valid"].any()
    assert np.all(nominal["normal_sum_norm_force"] < nominal["normal_sum_norm"])


@pytest.mark.parametrize("case", [pytest.param("frictionless", marks=pytest.mark.slow), "heavy"])
def test_impossible_grasps_are_rejected(scene, batches, case):
    if case == "heavy":  # 20 kg: the shared batch
        res = batches("heavy")["res"]
    else:
        res = run(scene, np.tile(NOMINAL, (8, 1)), np.arange(8), friction=0.0)
    assert not res["success"].any()
    assert not res["lift_passed"].any()
    # the hand still closes on the box; it is the lift that fails
    assert np.all(res["failure"] == mg.FAILURE_CAUSES.index("lift_slip")), res["failure"]
    assert not res["wrench_test_passed"].any()  # a box that slipped out resists nothing
    assert np.all(res["force_margin"] == 0.0)


def test_failure_code_is_zero_exactly_on_success(nominal):
    np.testing.assert_array_equal(nominal["failure"] == 0, nominal["success"])
    assert mg.FAILURE_CAUSES[0] == "success"


def test_force_margins_of_the_held_box(nominal):
    """The six-axis force test after the lift: the held box resists its own weight along every
    axis, and pushing it up into the palm (+z) is resisted more than pulling it out (-z)."""
    cfg = mg.GraspConfig()
    weight = cfg.object_mass * 9.81
    margin = nominal["force_margin"][nominal["success"]]  # (n, 6) N
    assert margin.shape[1] == 6 and mg.FORCE_DIRECTIONS[4:] == ("+z", "-z")
    assert np.all(margin >= 0) and np.all(margin <= cfg.force_cap * weight * (1 + 1e-5))
    assert nominal["wrench_test_passed"][nominal["success"]].mean() >= 0.9
    assert np.median(margin[:, 4]) > np.median(margin[:, 5])


@pytest.mark.slow  # 8 more worlds of the lift rollout, end to end
def test_force_test_can_be_switched_off(scene, nominal, compiles):
    """Without the force test the rollout is the same compiled program (the test is a stage
    of its own): no new compile, the same verdicts as with it. The first call compiled its
    stages ahead (stages.compile_ahead) into the same jit caches: nothing compiles again."""
    from mjxgrasp.batch import stages

    sims = stages.compiled_simulation.cache_info().currsize
    res = run(scene, np.tile(NOMINAL, (8, 1)), np.arange(8), force_test=False)
    assert stages.compiled_simulation.cache_info().currsize == sims
    assert not [c for c in compiles() if c[1] > 1.0], compiles()  # eager slices aside
    assert "force_margin" not in res and "wrench_test_passed" not in res
    for f in res:  # the first call of the nominal fixture: seeds 0-7
        np.testing.assert_array_equal(res[f], nominal[f][:8], err_msg=f)


def test_mixed_batch_gets_each_world_right(mixed):
    sizes, res = mixed
    thick = np.all(sizes == THICK, axis=1)
    nominal = np.all(sizes == NOMINAL, axis=1)
    assert not res["success"][thick].any()
    assert np.all(res["failure"][thick] == mg.FAILURE_CAUSES.index("ik"))
    assert res["success"][nominal].all() and res["success"][~thick].mean() >= 0.75


def test_the_verdict_is_physical_not_the_ik_tolerance(scene, mixed):
    """The quick start's 70 mm box: the IK misses ik_tolerance (1e-5 m) by a fraction of a
    millimetre, well inside the pads' radius, and the box is held: a success. A plan the hand
    cannot reach (THICK) is still an "ik" failure."""
    sizes, res = mixed
    held = np.all(sizes == QUICK, axis=1)
    thick = np.all(sizes == THICK, axis=1)
    assert held.sum() == 2
    assert not res["ik_converged"][held].any()
    assert np.all(res["ik_residual"][held] > mg.GraspConfig().ik_tolerance)
    assert np.all(res["ik_residual"][held] < scene.pad_radius.min())
    assert res["plan_usable"][held].all() and res["lift_passed"][held].all()
    assert res["success"][held].all(), res["failure"]
    assert not res["plan_usable"][thick].any() and not res["success"][thick].any()
    assert np.all(res["failure"][thick] == mg.FAILURE_CAUSES.index("ik"))
    # and its margin says held: the registry's ik check reads plan_usable, as the verdict does
    assert np.all(res["verdict_margin"][held] >= 0)


def test_the_margin_is_the_verdict_on_every_world_and_registered_check(mixed):
    """(verdict_margin >= 0) == success on every world, for the batch's own config and for every
    registered check added to it, under both protocols (the margin is the registry's)."""
    import custom_check  # noqa: F401  (a user's check, registered)

    from mjxgrasp.config import PROTOCOLS
    from mjxgrasp.metrics import failures, margin

    sizes, res = mixed
    np.testing.assert_array_equal(res["verdict_margin"] >= 0, res["success"])
    np.testing.assert_array_equal(
        res["fragile"], margin.fragile(res, mg.GraspConfig(), res["verdict_margin"]))
    assert res["success"].any() and not res["success"].all()
    for name in sorted(failures._REGISTRY):
        for protocol in PROTOCOLS:
            checks = None if name in mg.DEFAULT_CHECKS else (*mg.DEFAULT_CHECKS, name)
            cfg = mg.GraspConfig(protocol=protocol, checks=checks)
            success, _ = failures.judge(res, cfg)
            m = margin.verdict_margin(res, cfg)
            np.testing.assert_array_equal(m >= 0, success, err_msg=f"{name}, {protocol}")
            assert np.all((m >= -1) & (m <= 1))


def test_same_seed_and_size_give_the_same_result(nominal, mixed):
    """A world's result depends on its size and seed alone, not on its batch's company, its row,
    its chunk, whether it is recorded or whether the force test follows: the mixed batch's
    nominal rows (record_rollouts with trajectories, no force test) equal the rows of `nominal`
    (evaluate_grasp) with their seeds."""
    sizes, res = mixed
    rows = [i for i, (s, _) in enumerate(MIXED) if s is NOMINAL]
    seeds = [MIXED[i][1] for i in rows]
    assert {k // 8 for k in seeds} == {0, 1}  # both chunks of the 16-world call
    assert "trajectory" not in nominal and "force_margin" not in res  # mixed: no force test
    shared = set(res) - {"trajectory"}
    assert shared < set(nominal)
    for f in shared:
        np.testing.assert_array_equal(res[f][rows], nominal[f][seeds], err_msg=f)


def test_trajectory_recorded_on_request(mixed):
    sizes, res = mixed
    traj = res["trajectory"]
    assert traj.shape[0] == len(sizes) and traj.shape[1] >= 200 and traj.shape[2:] == (5, 3)
    assert np.isfinite(traj).all()
    # the recorded path ends where the judged fingertips are: on the nominal rows its ends give
    # the efficiency (on the rows whose plan the hand cannot reach exactly, THICK and QUICK,
    # they differ from it by up to 1.6%: the path's first point and rollout's tip_start are
    # not the same step)
    rows = np.all(sizes == NOMINAL, axis=1)
    moved = np.linalg.norm(traj[rows, -1] - traj[rows, 0], axis=-1)
    np.testing.assert_allclose(moved / (res["total_movement"][rows] + 1e-6),
                               res["movement_efficiency"][rows], rtol=1e-4, atol=1e-5)
    assert mg.GraspConfig().record_trajectory is False


@pytest.mark.slow  # a compile of its own (the paper's phases): 2-3 min on 2 cores
def test_paper_protocol(scene):
    # the six-axis test is not part of the paper's verdict: off, it costs no compile of its own
    res = run(scene, np.tile(NOMINAL, (8, 1)), np.arange(8), protocol="paper", force_test=False)
    assert res["perturbation_passed"].all()
    assert res["reach_success"].all()
    assert not res["lift_passed"].any()
    np.testing.assert_array_equal(res["success"], res["grasp_valid"] & res["perturbation_passed"])
    # Algorithm 1 as the paper defines it: four fingers against one thumb sum to about 3
    assert np.all(res["normal_sum_norm"] > 2.0) and not res["grasp_valid"].any()
    # spread (0.11 m) is checked before the normal sum
    first = np.where(res["contact_spread"] > 0.1, "spread", "normal_sum")
    np.testing.assert_array_equal(np.array(mg.FAILURE_CAUSES)[res["failure"]], first)


@pytest.mark.slow  # a compile of its own (the checks are part of the compile key): 2-3 min
def test_a_check_defined_in_a_test_judges_the_compiled_rollout(scene):
    """tests/custom_check.py's check, named in GraspConfig.checks, fails the held grasps of the
    mixed batch whose object moved more than its limit, inside the compiled rollout; every
    other verdict is the default checks' on the same quantities."""
    from custom_check import LIMIT, WITH_STEADY

    from mjxgrasp.metrics.failures import cause_names, judge

    sizes = np.array([s for s, _ in MIXED])
    cfg = mg.GraspConfig(force_test=False, checks=WITH_STEADY)
    res = run(scene, sizes, np.array([k for _, k in MIXED]), force_test=False,
              checks=WITH_STEADY)
    held, code = judge(res, cfg.replace(checks=None))
    shook = held & (res["max_displacement"] > LIMIT)
    assert shook.any() and (held & ~shook).any(), res["max_displacement"]
    np.testing.assert_array_equal(res["success"], held & ~shook)
    names = np.array(cause_names(cfg))
    want = np.where(res["ik_converged"], "unsteady", "ik")
    np.testing.assert_array_equal(names[res["failure"][shook]], want[shook])
    np.testing.assert_array_equal(names[res["failure"][~shook]],
                                  np.array(mg.FAILURE_CAUSES)[code[~shook]])


@pytest.mark.parametrize("sizes, seeds, match", [
    (np.ones((2, 2)) * 0.1, [0, 1], "object_size"),
    (np.array([[0.06, 0.158, np.nan]]), [0], "object_size"),
    (np.array([[0.06, -0.1, 0.2]]), [0], "object_size"),
    (np.array([[0.06, 0.158, 0.5]]), [0], r"0\.3"),
    (np.array([[0.06, 0.158, 0.21]]), [0.5], "seeds"),
    (np.array([[0.06, 0.158, 0.21]] * 2), [0], "seeds"),
])
def test_bad_input_raises_before_compiling(scene, sizes, seeds, match):
    with pytest.raises(ValueError, match=match):
        mg.evaluate_grasp(scene, sizes, np.asarray(seeds), mg.GraspConfig())


@pytest.mark.parametrize("kw, match", [
    (dict(protocol="shake"), "protocol"), (dict(impl="torch"), "impl"),
    (dict(friction=-1.0), "friction"), (dict(object_mass=0.0), "object_mass"),
    (dict(max_spread=0.0), "max_spread"), (dict(ik_iterations=0), "ik_iterations"),
])
def test_bad_config_raises(kw, match):
    with pytest.raises(ValueError, match=match):
        mg.GraspConfig(**kw)


def test_q1_of_the_thumb_over_grasp_is_zero(nominal):
    """Q1 of the judged contacts is exactly 0 for this grasp although it holds: with the thumb
    above and the fingertips below the box's centre, point contacts with Coulomb cones cannot
    resist a torque about y in one direction (it holds by the paper's 0.1 m spinning and rolling
    friction). A Q1 that left out the torques, or took the normals out of the object, would
    call it force closure. tests/test_hand.py sees Q1 > 0.05 for the opposition grasp, and
    tests/test_quality.py checks the metric itself against scipy."""
    held = nominal["success"]
    assert held.sum() >= 8 and nominal["contact_count"][held].min() >= 4
    np.testing.assert_array_equal(nominal["q1"], 0.0)


def test_large_cpu_batch_runs_in_chunks_of_eight(scene, monkeypatch):
    """On the CPU a batch of more than 8 worlds runs as calls of 8 (batching.cpu_chunk), the
    last padded with repeated rows, and the rows come back in order with the padding dropped.
    The MJX engine's stages are replaced by a row-wise function (the physics of chunked batches
    is checked by `nominal`, one call of 16, against 8-world calls in the tests above)."""
    import jax.numpy as jnp

    from mjxgrasp.batch import engines
    from mjxgrasp.batch.engines.mjx import MjxEngine
    from mjxgrasp.batch.worlds import Batch

    calls = []

    def fake_stages(self, batch, rows, record):
        calls.append(rows)
        assert batch.plans.distinct == 2 and not record
        size, seed = batch.size[rows], batch.seed[rows]
        return dict(value=jnp.asarray(size.sum(axis=1) * 1000 + seed), seed=jnp.asarray(seed))

    monkeypatch.setattr(MjxEngine, "_stages", fake_stages)
    sizes = np.array([NOMINAL, QUICK, NOMINAL] * 4)
    seeds = np.arange(12) + 100
    engine, cfg = engines.resolve(mg.GraspConfig())
    out, replay = engine.run(Batch.of(scene, sizes, seeds, cfg), False)
    assert [r.size for r in calls] == [8, 8] and replay is None
    np.testing.assert_array_equal(calls[0], np.arange(8))
    np.testing.assert_array_equal(calls[1], [8, 9, 10, 11, 8, 9, 10, 11])  # padded by repeats
    np.testing.assert_array_equal(np.asarray(out["seed"]), seeds)
    np.testing.assert_allclose(np.asarray(out["value"]), sizes.sum(axis=1) * 1000 + seeds,
                               rtol=1e-6)


@pytest.mark.slow  # 8 more worlds of the lift rollout, end to end
def test_rolling_and_torsional_friction_are_traced_and_matter(scene, nominal):
    """Absolute torsional / rolling friction: the paper's 0.1 m given explicitly is the
    default at friction 1 exactly; MuJoCo's defaults (0.005, 0.0001 m) drop the thumb-over grasp
    (it holds through rolling friction); neither recompiles."""
    from mjxgrasp.batch import stages
    from mjxgrasp.sim import world

    misses = stages.compiled_simulation.cache_info().misses
    boxes = np.tile(NOMINAL, (8, 1))
    explicit, default = (world.with_friction(scene, scene.mjx_model, world.contact_friction(
        mg.GraspConfig(**kw))).geom_friction for kw in
        (dict(torsional_friction=0.1, rolling_friction=0.1), {}))
    np.testing.assert_array_equal(explicit, default)  # so the rollout is the default's
    mujoco_default = run(scene, boxes, np.arange(8), torsional_friction=0.005,
                         rolling_friction=0.0001)
    assert stages.compiled_simulation.cache_info().misses == misses
    assert nominal["success"][:8].all() and not mujoco_default["success"].any()
    assert np.all(mujoco_default["failure"] == mg.FAILURE_CAUSES.index("lift_slip"))
    assert np.all(mujoco_default["object_rise"] < 0.05)


def _cpu_family() -> str:
    """The CPU whose XLA float32 rounding a pinned batch holds: the machine and a digest of its
    instruction-set flags (what XLA's code generator targets)."""
    import hashlib
    import pathlib
    import platform

    info = pathlib.Path("/proc/cpuinfo")
    lines = info.read_text().splitlines() if info.exists() else []
    flags = next((ln.split(":", 1)[1] for ln in lines if ln.startswith("flags")), "")
    digest = hashlib.sha1(" ".join(sorted(flags.split())).encode()).hexdigest()[:10]
    return f"{platform.machine()}_{digest}"


def test_the_box_verdicts_and_metrics_are_those_before_shapes_and_checks(mixed):
    """The shared mixed batch against what this code gave on the same CPU family
    (tests/data/mixed_<machine>_<flags digest>.npz: the 2-core AMD EPYCs of this project's CI,
    without AVX-512 (written when the rollout was split into phases) and with it (written
    before the XLA options became per-program)): every field bit-identical. On another CPU,
    against the batch from main 922dbcb (before the object shapes and the registry of checks): the same verdicts and
    failure causes, the plan and Q1 to float32 rounding, the rollout's metrics to a few mm (XLA's
    vector code rounds the float32 physics otherwise there: paths part by up to 2 mm, so the
    fewest contacts in the hold is compared only as none / some, the let_go check's reading)."""
    import pathlib

    data = pathlib.Path(__file__).parent / "data"
    res = mixed[1]
    pinned = data / f"mixed_{_cpu_family()}.npz"
    if pinned.exists():
        ref = np.load(pinned)
        for k in ref.files:
            np.testing.assert_array_equal(np.asarray(res[k]), ref[k], err_msg=k)
        return
    ref = np.load(data / "mixed_922dbcb.npz")
    metres = {"contact_spread", "max_displacement", "object_rise", "fingertip_error",
              "total_movement"}
    ratios = {"normal_sum_norm", "normal_sum_norm_force", "movement_efficiency"}
    for k in ref.files:
        got, want = np.asarray(res[k]), ref[k]
        if k == "hold_contacts":
            np.testing.assert_array_equal(got == 0, want == 0, err_msg=k)
        elif want.dtype.kind in "biu":
            np.testing.assert_array_equal(got, want, err_msg=k)
        elif k in metres or k in ratios:
            np.testing.assert_allclose(got, want, rtol=0, atol=3e-3 if k in metres else 0.06,
                                       err_msg=k)
        else:
            np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5, err_msg=k)


def test_cpu_stages_compile_with_their_own_xla_options():
    """On the CPU the stages compile with xla.STAGE_OPTIONS (XLA would refuse an option
    it does not know), as options of those programs: a plain jax.jit keeps XLA's defaults."""
    import jax
    import jax.numpy as jnp

    from mjxgrasp import xla

    x = jnp.linspace(0.0, 1.0, 16)
    f = xla.jit(lambda v: jnp.sin(v) * 2.0)
    np.testing.assert_allclose(np.asarray(f(x)), np.sin(np.asarray(x)) * 2.0, rtol=1e-6)
    lowered = f.lower(x)._lowering
    # private: where jax 0.10-0.11 keep them; a jax that moved them fails here, visibly
    assert hasattr(lowered, "_compiler_options_kvs"), f"jax {jax.__version__}: options moved"
    assert dict(lowered._compiler_options_kvs) == xla.STAGE_OPTIONS
    # every other program of the package: single-threaded Eigen too, fusion emitters kept
    other = xla.jit(lambda v: v, stage=False).lower(x)._lowering
    assert dict(other._compiler_options_kvs) == xla.CPU_OPTIONS
    assert xla.CPU_OPTIONS.items() <= xla.STAGE_OPTIONS.items()
    assert not dict(jax.jit(lambda v: v).lower(x)._lowering._compiler_options_kvs)
    with pytest.raises(Exception, match="compile option"):
        jax.jit(lambda v: v, compiler_options={"xla_cpu_no_such_option": False})(x)


def test_every_program_of_the_package_compiles_through_xla_jit():
    """No jax.jit of mjxgrasp's own bypasses xla.jit (whose options make a result independent of
    the process's XLA_FLAGS): a jit call or decorator anywhere else fails here."""
    import ast
    import pathlib

    pkg = pathlib.Path(mg.__file__).parent
    found = []
    for path in sorted(pkg.rglob("*.py")):
        if path.name == "xla.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in ("jit", "pmap") and \
                    isinstance(node.value, ast.Name) and node.value.id == "jax":
                found.append(f"{path.relative_to(pkg)}:{node.lineno}")
    assert not found, found


def _mixed_in_a_fresh_process(tmp_path, xla_flags):
    """The shared mixed batch computed by a fresh `python -c` (no conftest) with XLA_FLAGS set
    to xla_flags (None: unset); {field: array}."""
    import os
    import pathlib
    import subprocess
    import sys

    tests = pathlib.Path(__file__).parent
    out = tmp_path / "mixed.npz"
    code = ("import sys, numpy as np, batches; b = batches.compute('mixed'); "
            "np.savez(sys.argv[1], **b['res'])")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["PYTHONPATH"] = os.pathsep.join([str(tests), str(tests.parent)])
    if xla_flags is not None:
        env["XLA_FLAGS"] = xla_flags
    r = subprocess.run([sys.executable, "-c", code, str(out)], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return dict(np.load(out))


def _assert_same(got: dict, want: dict) -> None:
    assert set(got) == set(want)
    for k in want:
        np.testing.assert_array_equal(got[k], np.asarray(want[k]), err_msg=k)


@pytest.mark.slow  # a fresh process compiles the rollout again: minutes
def test_a_plain_python_process_gives_the_suites_mixed_batch(mixed, tmp_path):
    """One input, one verdict: `python -c` with no XLA_FLAGS (a user's script) computes the
    mixed batch bit for bit as the suite (and so the sweep, the same path) did."""
    _assert_same(_mixed_in_a_fresh_process(tmp_path, None), mixed[1])


@pytest.mark.slow
def test_a_users_xla_flags_do_not_change_the_mixed_batch(mixed, tmp_path):
    """XLA_FLAGS asking for multi-threaded Eigen (the setting that used to flip marginal grasps
    between a script and the sweep) leave the mixed batch bit-identical: the programs' own
    options win (a full compile: the flags are part of the compile cache's key)."""
    _assert_same(_mixed_in_a_fresh_process(tmp_path, "--xla_cpu_multi_thread_eigen=true"),
                 mixed[1])
