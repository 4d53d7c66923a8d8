"""Sharding a batch over devices and a study over processes.

No compilation: the padding and slicing arithmetic, and the multi-process sweep logic (parts,
merge, resume) with a fake rollout (tests/fakes.py) and threads standing in for processes; the
CLI as two real jax.distributed processes over 127.0.0.1 with the fake rollout
(tests/fake_sweep.py).

Small compiles: the planning stage (planner and IK, sharded as the simulation is) on 4 CPU
devices (XLA_FLAGS=--xla_force_host_platform_device_count=4) against 1 device.

Marked slow (run by .ci/run, not by the README's test command): evaluate_grasp on 4 CPU devices
against 1 device for B = 6, and the real sweep CLI as two jax.distributed processes against one
process. They share the persistent compilation cache (.jax_cache, tests/conftest.py): the
1-device program is the default config's, the 4-device one is its own compile, and process 1 of
the distributed run always compiles afresh (JAX's CPU cache key holds the device ids, and only
process 0 writes the cache).
"""

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from mjxgrasp.batch import multihost
from mjxgrasp.constants import CRACKER_BOX_SIZE
from mjxgrasp.batching import bucket_size
from mjxgrasp.report.results import part_dir, read_results, read_trajectories
from mjxgrasp.config import GraspConfig
from mjxgrasp.batching import pad_index
from mjxgrasp.study import run as study

from mjxgrasp import sweep
from fakes import fake_evaluate

ROOT = Path(__file__).resolve().parents[1]
WORKER = ROOT / "tests" / "shard_worker.py"
FAKE_SWEEP = ROOT / "tests" / "fake_sweep.py"


# ----------------------------------------------------------------------------- arithmetic
@pytest.mark.parametrize("n_devices", [1, 2, 3, 4])
def test_padding_loses_and_duplicates_no_row(n_devices):
    for b in range(1, 21):
        n = bucket_size(b, n_devices)
        assert n >= b and n % n_devices == 0, (b, n)
        per = n // n_devices
        assert bucket_size(per) == per, (b, per)  # each device runs a 1-device bucket shape
        idx = pad_index(b, n)
        blocks = np.split(idx, n_devices)  # what each device gets
        rows = np.concatenate(blocks)[:b]  # results gathered, padding dropped
        np.testing.assert_array_equal(rows, np.arange(b), err_msg=f"b={b}")
        assert set(idx.tolist()) == set(range(b))
    assert bucket_size(6, 1) == 8 and bucket_size(6, 4) == 32 and bucket_size(1000, 4) == 1024


def test_process_slices_partition_the_pairs():
    for n in range(0, 21):
        for count in range(1, 6):
            parts = [np.arange(n)[multihost.process_slice(n, k, count)] for k in range(count)]
            np.testing.assert_array_equal(np.concatenate(parts), np.arange(n))
            lengths = [len(p) for p in parts]
            assert max(lengths) - min(lengths) <= 1, (n, count, lengths)
    with pytest.raises(ValueError):
        multihost.process_slice(4, 2, 2)


def test_no_distributed_start_without_a_launch():
    assert multihost.initialize(environ={}) == (0, 1)
    assert multihost.initialize(num_processes=1, environ={}) == (0, 1)
    assert not multihost.cluster_launch({"SLURM_JOB_ID": "1", "SLURM_PROCID": "0",
                                         "SLURM_NTASKS": "1"})
    assert multihost.cluster_launch({"SLURM_JOB_ID": "1", "SLURM_PROCID": "0",
                                     "SLURM_STEP_NUM_TASKS": "4"})
    assert multihost.cluster_launch({"OMPI_MCA_orte_hnp_uri": "x", "OMPI_COMM_WORLD_SIZE": "2"})
    with pytest.raises(ValueError, match="JAX_NUM_PROCESSES"):
        multihost.initialize(environ={"JAX_NUM_PROCESSES": "two"})


# ----------------------------------------------------------------------------- sweep logic, fake rollouts

SIZES = ((0.05, 0.158, 0.21), CRACKER_BOX_SIZE)
FAKE_STUDY = dict(sizes=SIZES, seeds=5, cfg=GraspConfig(record_trajectory=True), batch_size=3,
                  progress=False, quiet=True, scene=object(), render=False)


class _ThreadProcesses:
    """process_info and barrier for `count` threads, each one 'process'."""

    def __init__(self, count):
        self.count, self.local = count, threading.local()
        self._barrier = threading.Barrier(count)  # reusable: the stages pass it in turn

    def process_info(self):
        return getattr(self.local, "index", 0), self.count

    def barrier(self, name, timeout_s):
        self._barrier.wait(timeout=60)

    def run(self, fn):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(multihost, "process_info", self.process_info)
            mp.setattr(multihost, "barrier", self.barrier)
            return self._run(fn)

    def _run(self, fn):
        out, errors = {}, []

        def target(k):
            self.local.index = k
            try:
                out[k] = fn()
            except BaseException as e:  # noqa: BLE001 (reported below)
                errors.append(e)

        threads = [threading.Thread(target=target, args=(k,)) for k in range(self.count)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        if errors:
            raise errors[0]
        return out


@pytest.fixture(scope="module")
def fake_reference(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setattr(study, "_evaluate", fake_evaluate)
    out = tmp_path_factory.mktemp("fake") / "single"
    sweep.run_study(out=out, **FAKE_STUDY)
    yield out
    mp.undo()


def _same_folder(a: Path, b: Path):
    assert (a / "results.csv").read_text() == (b / "results.csv").read_text()
    assert (a / "table1.md").read_text() == (b / "table1.md").read_text()
    np.testing.assert_array_equal(read_trajectories(a)["trajectory"],
                                  read_trajectories(b)["trajectory"])
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sa["sizes"] == sb["sizes"] and sa["overall"] == sb["overall"]
    assert sa["study"]["n_pairs"] == sb["study"]["n_pairs"]
    assert {p.name for p in (a / "figures").glob("*.png")} == \
        {p.name for p in (b / "figures").glob("*.png")}


def test_three_processes_merge_to_the_single_process_folder(fake_reference, tmp_path,
                                                            monkeypatch):
    monkeypatch.setattr(study, "_evaluate", fake_evaluate)
    out = tmp_path / "multi"
    got = _ThreadProcesses(3).run(lambda: sweep.run_study(out=out, **FAKE_STUDY))
    _same_folder(out, fake_reference)
    assert got[1] == got[2] == json.loads((out / "summary.json").read_text())
    assert got[0]["processes"] == 3 and got[0]["n_rollouts"] == 10
    counts = [len(read_results(part_dir(out, k) / "chunks" / p.name)["seed"])
              for k in range(3) for p in (part_dir(out, k) / "chunks").glob("chunk_*.csv")]
    assert sum(counts) == 10  # each pair run once, in batches of at most 3
    assert not (out / "chunks").exists()

    # lose a chunk of process 1; one process resumes: only those pairs run, into DIR/chunks
    lost = sorted((part_dir(out, 1) / "chunks").glob("chunk_*.csv"))[0]
    n_lost = len(read_results(lost)["seed"])
    lost.unlink()
    with pytest.raises(ValueError, match="not saved yet"):
        sweep.merge_study(out)
    sweep.run_study(out=out, resume=True, **FAKE_STUDY)
    assert len(read_results(out / "chunks" / "chunk_00000.csv")["seed"]) == n_lost
    _same_folder(out, fake_reference)
    (out / "results.csv").unlink()
    sweep.merge_study(out)  # the --merge step alone
    _same_folder(out, fake_reference)


def test_multi_process_folder_refuses_a_fresh_run_and_other_settings(fake_reference, monkeypatch):
    monkeypatch.setattr(study, "_evaluate", fake_evaluate)
    with pytest.raises(FileExistsError):
        _ThreadProcesses(2).run(lambda: sweep.run_study(out=fake_reference, **FAKE_STUDY))
    other = FAKE_STUDY | dict(cfg=GraspConfig(record_trajectory=True, friction=0.5))
    with pytest.raises(ValueError, match="settings differ"):
        _ThreadProcesses(2).run(
            lambda: sweep.run_study(out=fake_reference, resume=True, **other))


# ----------------------------------------------------------------------------- real rollouts, subprocesses
CLI = ["--sizes", *(",".join(map(str, s)) for s in SIZES), "--seeds", "2", "--batch-size", "2",
       "--protocol", "lift", "--trajectory", "--no-progress", "--no-render"]


def _env(**extra) -> dict:
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env.update(JAX_PLATFORMS="cpu", **extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _start(args, log: Path, **env) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], cwd=ROOT, env=_env(**env),
                            stdout=log.open("w"), stderr=subprocess.STDOUT)


def _wait(procs: dict, logs: Path, timeout_s=1500) -> None:
    for name, p in procs.items():
        try:
            rc = p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            rc = "timeout"
        if rc != 0:
            for q in procs.values():
                if q.poll() is None:
                    q.kill()
            raise AssertionError(f"{name} exited {rc}:\n{(logs / f'{name}.log').read_text()[-4000:]}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _distributed(d: Path, script: list, **env) -> dict:
    """The study CLI as two jax.distributed processes over 127.0.0.1 into d/dist."""
    coord = f"127.0.0.1:{_free_port()}"
    dist = [*script, *CLI, "--out", str(d / "dist"), "--coordinator", coord,
            "--num-processes", "2"]
    return {"dist0": _start([*dist, "--process-id", "0"], d / "dist0.log", **env),
            "dist1": _start([*dist, "--process-id", "1"], d / "dist1.log", **env)}


def _check_distributed(dist: Path, single: Path, log1: Path) -> None:
    _same_folder(dist, single)
    assert len(read_results(dist)["seed"]) == 4
    summary = json.loads((dist / "summary.json").read_text())
    assert summary["processes"] == 2 and summary["device_info"]["processes"] == 2
    for k in (0, 1):  # each process ran its two pairs into its own part
        part = read_results(part_dir(dist, k) / "chunks" / "chunk_00000.csv")
        assert len(part["seed"]) == 2
    assert "process 1 of 2" in log1.read_text()


@pytest.mark.slow  # real processes and jax.distributed
def test_two_fake_processes_merge_to_the_single_process_folder(tmp_path):
    """Real processes and jax.distributed, fake physics: the CLI's process handling."""
    script = [str(FAKE_SWEEP)]
    _wait(_distributed(tmp_path, script) | {
        "single": _start([*script, *CLI, "--out", str(tmp_path / "single")],
                         tmp_path / "single.log")}, tmp_path)
    _check_distributed(tmp_path / "dist", tmp_path / "single", tmp_path / "dist1.log")


@pytest.mark.slow  # two processes compile the plan stage
def test_plan_stage_on_four_devices_gives_the_one_device_plan(tmp_path):
    """The planning stage is split over devices as the simulation is (shard_rows, padding,
    block layout): 4 devices give the 1-device plan bit for bit."""
    _wait({"plan4": _start([str(WORKER), str(tmp_path / "plan4.npz"), "6", "plan"],
                           tmp_path / "plan4.log",
                           XLA_FLAGS="--xla_force_host_platform_device_count=4"),
           "plan1": _start([str(WORKER), str(tmp_path / "plan1.npz"), "6", "plan"],
                           tmp_path / "plan1.log")}, tmp_path)
    one, four = (np.load(tmp_path / f) for f in ("plan1.npz", "plan4.npz"))
    assert int(one["n_devices"]) == 1 and int(four["n_devices"]) == 4
    assert set(one.files) == set(four.files) and {"path", "plan_contact"} <= set(one.files)
    for k in sorted(set(one.files) - {"n_devices"}):
        assert one[k].shape[0] == 6, k
        np.testing.assert_array_equal(one[k], four[k], err_msg=k)
    # the two box sizes got different plans: the rows were not mixed up
    assert not np.allclose(one["plan_contact"][0], one["plan_contact"][1])


@pytest.fixture(scope="module")
def subprocess_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("sharding")
    t0 = time.perf_counter()
    # 1: the study as two processes (process 0 compiles the 1-device program and writes the
    #    cache, process 1 compiles its own) beside the 4-device evaluate_grasp
    procs = _distributed(d, ["-m", "mjxgrasp.sweep"])
    _wait(procs | {"dev4": _start([str(WORKER), str(d / "dev4.npz"), "6"], d / "dev4.log",
                                  XLA_FLAGS="--xla_force_host_platform_device_count=4")}, d)
    # 2: the same study in one process, and the 1-device evaluate_grasp (both from the cache)
    _wait({"single": _start(["-m", "mjxgrasp.sweep", *CLI, "--out", str(d / "single")],
                            d / "single.log"),
           "dev1": _start([str(WORKER), str(d / "dev1.npz"), "6"], d / "dev1.log")}, d)
    print(f"\ntest_sharding subprocesses: {time.perf_counter() - t0:.0f} s")
    return d


@pytest.mark.slow
def test_four_devices_give_the_one_device_results(subprocess_runs):
    one, four = (np.load(subprocess_runs / f) for f in ("dev1.npz", "dev4.npz"))
    assert int(one["n_devices"]) == 1 and int(four["n_devices"]) == 4
    assert set(one.files) == set(four.files) and "trajectory" in one.files
    for k in sorted(set(one.files) - {"n_devices"}):
        assert one[k].shape == four[k].shape and one[k].shape[0] == 6, k
        assert one[k].dtype == four[k].dtype, k
        np.testing.assert_array_equal(one[k], four[k], err_msg=k)


@pytest.mark.slow
def test_two_processes_merge_to_the_single_process_folder(subprocess_runs):
    _check_distributed(subprocess_runs / "dist", subprocess_runs / "single",
                       subprocess_runs / "dist1.log")
