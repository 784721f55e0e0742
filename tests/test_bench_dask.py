"""The bench on Dask distributed: a real scheduler and workers on 127.0.0.1
give the same rows as this process, with 1 worker or 2, local cluster or
``--scheduler``."""

import json
import subprocess
import sys
import time

import pytest

from vib2move_drake import bench
from vib2move_drake.cli import main
from vib2move_drake.scenario import load_scenario

#: A tiny bench: 2 plates x 2 trials, planar gripper.
PLATES, TRIALS, SEED = [1, 4], 2, 11


@pytest.fixture(scope="module")
def scenario():
    scenario = load_scenario()
    scenario.robot.enabled = False
    return scenario


@pytest.fixture(scope="module")
def in_process(scenario):
    return bench.run_bench(scenario, trials=TRIALS, seed=SEED,
                           plate_ids=PLATES, progress=False)["trials"]


@pytest.fixture
def scheduler(tmp_path):
    """`dask scheduler` and `dask worker` (2 processes, 1 thread each)
    bound to 127.0.0.1; yields the scheduler's address."""
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler",
         "--host", "127.0.0.1", "--port", "0", "--dashboard-address",
         "127.0.0.1:0", "--scheduler-file", str(file)],
        stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address,
             "--host", "127.0.0.1", "--nworkers", "2", "--nthreads", "1",
             "--no-dashboard"], stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.mark.slow
def test_local_cluster_gives_the_rows_of_this_process(scenario, in_process):
    # One worker, its trials each in a new child process (recycle 1).
    engine = bench.Engine(workers=1)
    with engine:
        assert len(engine.client.scheduler_info()["workers"]) == 1
        assert engine.client.scheduler.address.startswith(
            "tcp://127.0.0.1:")
        rows = bench.run_bench(scenario, trials=TRIALS, seed=SEED,
                               plate_ids=PLATES, engine=engine,
                               recycle=1, progress=False)["trials"]
    assert len(rows) == len(PLATES) * TRIALS
    assert bench.comparable(rows) == bench.comparable(in_process)


@pytest.mark.slow
def test_bench_on_a_scheduler_streams_the_rows_of_this_process(
        in_process, scheduler, tmp_path, capsys):
    # Two workers, the trials in the workers themselves (recycle 0).
    out = tmp_path / "bench"
    assert main(["bench", "--scheduler", scheduler, "--recycle", "0",
                 "--plates",
                 ",".join(map(str, PLATES)), "--trials", str(TRIALS),
                 "--seed", str(SEED), "--out", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["engine"] == f"2 workers of the scheduler at {scheduler}"
    assert result["ran"] == len(PLATES) * TRIALS
    rows = [json.loads(line) for line in
            (out / "trials.jsonl").read_text().splitlines()]
    assert bench.comparable(rows) == bench.comparable(in_process)
    saved = json.loads((out / "trials.json").read_text())
    assert bench.comparable(saved["trials"]) == bench.comparable(in_process)
