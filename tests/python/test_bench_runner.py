"""The benchmark runner: resume after a kill, crash isolation, config checks, the process pool and Ray."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from igv.bench.methods import Method, available_methods, register_method
from igv.bench.pairs import build_prior_task
from igv.bench.report import summarise
from igv.bench.runner import run_bench
from igv.bench.store import RESULTS_FILE, load_results, prepare
from igv.bench.tasks import BenchConfig, BenchError, make_tasks
from igv.bench.worker import init_worker

STEPS = 40
TOUR = 200


def _config(methods: list[str], **kw) -> BenchConfig:
    return BenchConfig(
        count=[1], relocation=[1.0], methods=methods, max_steps=STEPS, prior_tour_steps=TOUR, **kw
    )


@pytest.fixture(scope="module")
def priors(tmp_path_factory) -> Path:
    """A folder with the bundled episode's prior (built once; each test copies it into its own run)."""
    init_worker(1)
    out = tmp_path_factory.mktemp("bench-template")
    config = _config(["random"])
    episodes = prepare(config, out)
    task = make_tasks(config, out, episodes)[0]
    result = build_prior_task(None, episodes[0]["house"], task.prior_path, 0, TOUR)
    assert result["error"] is None, result["error"]
    return out / "priors"


def _run_dir(tmp_path: Path, priors: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(priors, out / "priors")
    return out


class _RaisingPolicy:
    def reset(self) -> None:
        pass

    def decide(self, obs, maps):
        raise RuntimeError(f"boom at step {obs.step}")


register_method(
    Method("test-raises", "raises in decide (test only)", lambda ctx: _RaisingPolicy(), uses_prior=False),
    replace=True,
)

GATE_ENV = "IGV_TEST_BENCH_GATE"


class _GatedPolicy:
    """The seeded random walk, held while the file named by $IGV_TEST_BENCH_GATE exists (at the episode's
    start, as the agent resets it, and at every decision): a pair that never finishes while the gate is
    there, and an ordinary random-walk pair once it is gone."""

    def __init__(self, seed: int) -> None:
        from igv.planning.baselines import RandomWalkPolicy

        self.inner = RandomWalkPolicy(seed=seed)

    @staticmethod
    def _hold() -> None:
        gate = os.environ.get(GATE_ENV)
        while gate and os.path.exists(gate):
            time.sleep(0.05)

    def reset(self) -> None:
        self._hold()
        self.inner.reset()

    def decide(self, obs, maps):
        self._hold()
        return self.inner.decide(obs, maps)


for _name in ("test-gated", "test-gated-2", "test-gated-3"):
    register_method(
        Method(
            _name, "random walk held by a gate file (test only)", lambda ctx: _GatedPolicy(ctx.seed), False
        ),
        replace=True,
    )


def test_resume_after_kill_completes_without_duplicates(tmp_path, priors):
    out = _run_dir(tmp_path, priors)
    methods = ["random", "oracle", "frontier"]
    cmd = [sys.executable, "-m", "igv", "bench", "--count", "1", "--relocation", "1.0"]
    cmd += ["--methods", ",".join(methods), "--max-steps", str(STEPS), "--prior-tour-steps", str(TOUR)]
    cmd += ["--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    results = out / RESULTS_FILE
    deadline = time.monotonic() + 600  # an upper bound on the first pair, not a speed requirement
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= 1:
                break
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()[-2000:]
    before = load_results(out)
    assert 1 <= len(before) < len(methods)
    summary = run_bench(_config(methods), out, progress=False)
    assert summary == summary | {"pairs": 3, "skipped": len(before), "ran": 3 - len(before)}
    after = load_results(out)
    keys = [r["key"] for r in after]
    assert len(keys) == len(set(keys)) == 3
    assert sorted(r["method"] for r in after) == sorted(methods)
    assert after[: len(before)] == before  # finished pairs were not rerun
    # A third run has nothing left to do.
    assert run_bench(_config(methods), out, progress=False)["ran"] == 0


GATED = ["random", "test-gated", "test-gated-2", "test-gated-3"]
GATED_STEPS = 12
# What a pair's record says about the episode (the rest is provenance: wall times, worker, finish time).
OUTCOME = ("key", "method", "status", "success", "spl", "soft_spl", "steps", "path_length", "failure_cause")


def _outcome(record: dict) -> dict:
    return {k: record[k] for k in OUTCOME}


def _gated_config(**kw) -> BenchConfig:
    return _config(GATED, **kw).model_copy(update={"max_steps": GATED_STEPS})


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, priors) -> dict[str, dict]:
    """The gated benchmark run to the end without a gate or an interrupt (in this process)."""
    out = _run_dir(tmp_path_factory.mktemp("uninterrupted"), priors)
    run_bench(_gated_config(), out, progress=False)
    records = load_results(out)
    assert all(r["status"] == "ok" for r in records), [r["error"] for r in records]
    return {r["key"]: _outcome(r) for r in records}


@pytest.mark.parametrize(("workers", "to"), [(1, "group"), (2, "driver")])
def test_sigint_stops_at_once_and_the_folder_resumes_to_the_same_records(
    tmp_path, priors, uninterrupted, workers, to
):
    """SIGINT while pairs that never finish are in flight (and, with the pool, one more is queued): the
    driver exits without waiting for them, says what it kept, leaves no worker behind, and the folder
    resumes to the records of an uninterrupted run (no duplicate, nothing lost). ``group``: Ctrl-C in a
    terminal (the whole process group); ``driver``: ``kill -INT`` of the driver alone (the workers do not
    see the signal, so only the driver can stop them)."""
    out = _run_dir(tmp_path, priors)
    gate = tmp_path / "gate"
    gate.touch()  # the test-gated pairs hold while it exists
    driver = tmp_path / "driver.py"  # igv bench with the test methods registered (in the spawned workers too)
    driver.write_text(
        f"import signal, sys\nsys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "import test_bench_runner  # noqa: F401  registers the test methods\n"
        "if __name__ == '__main__':\n"
        # A background job of a non-interactive shell (`make test &`, some CI runners) inherits SIGINT
        # ignored, and Python keeps it ignored; a terminal's Ctrl-C, which this test plays, is not.
        "    signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "    from igv.cli import main\n"
        "    sys.argv[0] = 'igv'\n"
        "    main()\n"
    )
    cmd = [sys.executable, str(driver), "bench", "--count", "1", "--relocation", "1.0"]
    cmd += ["--methods", ",".join(GATED), "--max-steps", str(GATED_STEPS), "--prior-tour-steps", str(TOUR)]
    cmd += ["--workers", str(workers), "--out", str(out), "--no-progress"]
    env = {**os.environ, GATE_ENV: str(gate)}
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    results = out / RESULTS_FILE
    try:
        # The random pair finishes; a gated one (with two workers: two, a third queued) is in flight.
        deadline = time.monotonic() + 600  # an upper bound on the first pair, not a speed requirement
        while time.monotonic() < deadline and proc.poll() is None and not results.exists():
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()[1].decode()[-3000:]
        assert results.exists(), "no pair finished in 600 s"
        if to == "group":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        interrupted = time.monotonic()
        # Without the interrupt handling the driver never exits (the gated pairs hold forever), so this
        # bound says "does not wait for the pairs in flight"; it is far above the seconds it takes.
        try:
            _, stderr = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail("igv bench still runs 60 s after SIGINT: it waits for the pairs in flight")
        exit_s = time.monotonic() - interrupted
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    stderr = stderr.decode()
    assert proc.returncode == 130, stderr[-3000:]  # 128 + SIGINT, as for any interrupted command
    assert "Traceback" not in stderr, stderr[-3000:]
    kept = load_results(out)
    assert [r["method"] for r in kept] == ["random"]
    assert f"interrupted: 1 of 4 pairs are finished and kept in {results}" in stderr, stderr[-3000:]
    assert "the other 3 (the ones in flight and the ones not started)" in stderr
    # No worker outlives the driver (the session holds the driver and its pool).
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("a worker process outlived the interrupted driver")
    print(f"workers={workers}: exited {exit_s:.1f} s after SIGINT")
    # Gate gone, the folder resumes (here, in this process: one worker) to the uninterrupted run's records.
    gate.unlink()
    summary = run_bench(_gated_config(), out, progress=False)
    assert summary == summary | {"pairs": 4, "skipped": 1, "ran": 3}
    after = load_results(out)
    assert after[0] == kept[0]  # the kept pair is not rerun
    keys = [r["key"] for r in after]
    assert len(keys) == len(set(keys)) == 4
    assert {r["key"]: _outcome(r) for r in after} == uninterrupted


def test_a_crashing_method_is_recorded_and_the_run_goes_on(tmp_path, priors):
    out = _run_dir(tmp_path, priors)
    run_bench(_config(["test-raises", "random"]), out, progress=False)
    records = {r["method"]: r for r in load_results(out)}
    crashed = records["test-raises"]
    assert crashed["status"] == "error" and crashed["failure_cause"] == "error" and not crashed["success"]
    assert "Traceback" in crashed["error"] and "RuntimeError: boom at step 12" in crashed["error"]
    assert records["random"]["status"] == "ok"
    level = summarise(list(records.values()), reference="random", resamples=100)["levels"]["1"]
    assert level["methods"]["test-raises"]["failure_causes"]["error"] == 1
    # --retry-errors runs it again (and it fails again, recorded as the latest record for that pair).
    assert run_bench(_config(["test-raises", "random"]), out, progress=False, retry_errors=True)["ran"] == 1


def test_config_of_an_existing_run_must_match(tmp_path, priors):
    out = _run_dir(tmp_path, priors)
    prepare(_config(["random"]), out)
    saved = json.loads((out / "config.json").read_text())
    assert saved["config"]["max_steps"] == STEPS and set(saved["methods"]) == {"random"}
    prepare(_config(["random", "vlfm"], workers=2), out)  # methods and workers may change
    with pytest.raises(BenchError, match="max_steps differ"):
        prepare(BenchConfig(count=[1], methods=["random"], max_steps=STEPS + 1, prior_tour_steps=TOUR), out)
    with pytest.raises(BenchError, match="other settings|episodes made from"):
        prepare(_config(["random"], episode_seed=5), out)


def test_process_pool_runs_every_pair_in_workers(tmp_path, priors):
    out = _run_dir(tmp_path, priors)
    summary = run_bench(_config(["random", "oracle"], workers=2), out, progress=False)
    assert summary["ran"] == 2
    records = load_results(out)
    assert sorted(r["method"] for r in records) == ["oracle", "random"]
    assert all(r["status"] == "ok" for r in records), [r["error"] for r in records]
    assert all(not r["worker"].endswith(f":{os.getpid()}") for r in records)
    slots = sorted(p.name for p in (out / "embeddings").iterdir())
    assert slots and set(slots) <= {"slot0", "slot1"}
    # Each worker flushed its captions' embeddings after its pair (fewer than an autosave's worth).
    assert all(list((out / "embeddings" / slot).glob("*.npy")) for slot in slots)


def test_ray_local_cluster(tmp_path, priors):
    ray = pytest.importorskip("ray", reason="ray is an optional extra: pip install 'igv[ray]'")
    out = _run_dir(tmp_path, priors)
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        summary = run_bench(_config(["random"], ray_address="auto"), out, progress=False)
    finally:
        ray.shutdown()
    assert summary["ran"] == 1
    records = load_results(out)
    assert all(r["status"] == "ok" for r in records), [r["error"] for r in records]
    assert [r["method"] for r in records] == ["random"]
    assert all(not r["worker"].endswith(f":{os.getpid()}") for r in records)


def test_cli_lists_methods_and_reports_missing_results(tmp_path):
    from typer.testing import CliRunner

    from igv.cli import app

    runner = CliRunner()
    listed = runner.invoke(app, ["bench", "--list-methods"])
    assert listed.exit_code == 0
    names = [line.split()[0] for line in listed.output.splitlines() if line.strip()]
    # The registry itself is checked against the paper's list in test_baselines.py.
    assert names == [m.name for m in available_methods()]
    missing = runner.invoke(app, ["report", str(tmp_path / "nothing")])
    assert missing.exit_code == 2 and "results.jsonl does not exist" in missing.output
    bad = runner.invoke(app, ["bench", "--methods", "random,nope", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "unknown method 'nope'" in bad.output


def test_pool_workers_die_with_a_killed_driver(tmp_path):
    """A driver killed with SIGKILL cannot shut its pool down; its workers must not keep running."""
    import signal
    import subprocess
    import sys
    import time

    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux-only")
    script = tmp_path / "driver.py"
    script.write_text(
        "import multiprocessing as mp, os, sys, time\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from igv.bench.worker import exit_with_parent\n"
        "if __name__ == '__main__':\n"
        "    spawn = mp.get_context('spawn')\n"
        "    pool = ProcessPoolExecutor(1, mp_context=spawn, initializer=exit_with_parent)\n"
        "    print(pool.submit(os.getpid).result(), flush=True)\n"
        "    time.sleep(60)\n"
    )
    driver = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    worker = int(driver.stdout.readline())
    os.kill(worker, 0)  # alive while the driver is
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    deadline = time.monotonic() + 60  # the kernel signals at once; this only bounds a busy machine's delay
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(worker, signal.SIGKILL)
    pytest.fail(f"worker {worker} outlived its killed driver")


def test_code_version_from_the_checkout_and_from_an_installed_package(tmp_path):
    from igv.bench import store

    checkout = Path(store.__file__).resolve().parents[3]
    if not (checkout / ".git").exists():
        pytest.skip("not running from a git checkout")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=checkout, capture_output=True, text=True)
    assert store._code_version()["commit"] == head.stdout.strip()
    # An installed package (no checkout around it) reads what its build recorded.
    installed = tmp_path / "site-packages" / "igv"
    (installed / "bench").mkdir(parents=True)
    (installed / "build_info.json").write_text('{"commit": "abc123", "dirty": false}\n')
    assert store._code_version(installed / "bench" / "store.py") == {"commit": "abc123", "dirty": False}
    (installed / "build_info.json").unlink()
    assert store._code_version(installed / "bench" / "store.py") == {"commit": None, "dirty": None}


def test_build_info_script_records_the_commit(tmp_path):
    cmake = shutil.which("cmake")
    if cmake is None:
        pytest.skip("cmake not on PATH")
    checkout = Path(__file__).resolve().parents[2]
    out = tmp_path / "build_info.json"
    subprocess.run(
        [cmake, f"-DSRC={checkout}", f"-DOUT={out}", "-P", str(checkout / "cmake" / "IgvBuildInfo.cmake")],
        check=True,
    )
    info = json.loads(out.read_text())
    if (checkout / ".git").exists():
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=checkout, capture_output=True, text=True)
        assert info["commit"] == head.stdout.strip() and isinstance(info["dirty"], bool)
    else:
        assert info == {"commit": None, "dirty": None}


def test_bench_config_file_reaches_the_saved_config_and_the_native_planner(tmp_path, priors):
    from typer.testing import CliRunner

    from igv.cli import app

    out = _run_dir(tmp_path, priors)
    run_yaml = tmp_path / "run.yaml"
    run_yaml.write_text("planner: {max_nodes: 777}\nagent: {verify_frames: 4}\n", encoding="utf-8")
    args = ["bench", "--count", "1", "--methods", "igm-only,random", "--max-steps", str(STEPS)]
    args += ["--prior-tour-steps", str(TOUR), "--config", str(run_yaml), "--out", str(out), "--no-progress"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    saved = json.loads((out / "config.json").read_text())["config"]["run"]
    assert saved["planner"]["max_nodes"] == 777 and saved["agent"]["verify_frames"] == 4
    records = {r["method"]: r for r in load_results(out)}
    assert records["igm-only"]["status"] == "ok", records["igm-only"]["error"]
    # Read back from the C++ planner of the pair: the run's setting plus the method's Table II switches.
    changed = records["igm-only"]["planner"]
    assert changed["max_nodes"] == 777 and changed["use_gating"] is False and changed["w_vlm"] == 0.0
    assert records["random"]["planner"] is None  # a baseline has no IGV-RRT planner


def test_a_stored_config_without_the_run_section_loads_with_its_map_keys(tmp_path):
    # docs/results/protocol*/config.json were written when the map settings were in "agent".
    stored = Path(__file__).resolve().parents[2] / "docs" / "results" / "protocol_tr0" / "config.json"
    config = BenchConfig.model_validate(json.loads(stored.read_text())["config"])
    assert config.run.maps.map_resolution == 0.05 and config.run.maps.explore_range == 3.0
    assert config.run.agent.lookahead == 0.35 and config.methods[-1] == "igv-rrt"
    assert config.run.perception.embedder.backend == "torch"  # what those runs embedded with
