"""Where the tasks run: in this process, in a spawn-based process pool, or on a Ray cluster.

Every executor first builds the missing priors (pairs need their house's prior), then runs the pairs, and
hands each result to the driver's callbacks as it arrives (``on_prior``, ``on_result``). A worker process
that dies is recorded as an error for the pairs it held (after one retry), and the run goes on.

An interrupt (Ctrl-C: ``KeyboardInterrupt`` in the driver) stops the run at once, not after the pairs in
flight: pool workers ignore SIGINT (a terminal sends it to the whole process group; the driver decides) and
are terminated, queued pairs are cancelled, Ray tasks are cancelled. What was handed to ``on_result``
before is kept; the pairs that were in flight are simply not recorded, so a resume runs them again.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from igv.bench.pairs import build_prior_task, failed_record, run_pair
from igv.bench.tasks import BenchConfig, BenchError, PairTask
from igv.bench.worker import init_pool_worker, init_worker

OnResult = Callable[[dict[str, Any]], None]
# A unit of work: a pair (``run_pair``) or a whole sequence of searches (``igv.bench.sequence``); the
# task is plain data with a unique ``key``, its runner a module-level function (it pickles by name).
RunTask = Callable[[Any], dict[str, Any]]
FailTask = Callable[[Any, str], dict[str, Any]]


@dataclass(frozen=True)
class Run:
    """One run's work and where its results go: the executors below all take one (see ``execute``)."""

    config: BenchConfig
    priors: list[tuple]
    pending: list[PairTask]
    on_result: OnResult
    on_prior: OnResult
    run_task: RunTask = run_pair
    fail_task: FailTask = failed_record


def execute(
    config: BenchConfig,
    priors: list[tuple],
    pending: list[PairTask],
    on_result: OnResult,
    on_prior: OnResult,
    run_task: RunTask = run_pair,
    fail_task: FailTask = failed_record,
) -> None:
    """Runs the tasks where the config says: ``ray_address`` set: Ray; ``workers = K > 1``: a pool of K
    processes; otherwise this process. ``run_task(task)`` computes a task's result (default: a pair's
    record), ``fail_task(task, why)`` stands for the result of a task whose worker was lost."""
    run = Run(config, priors, pending, on_result, on_prior, run_task, fail_task)
    if config.ray_address is not None:
        run_ray(run)
    elif config.workers > 1:
        run_pool(run)
    else:
        run_here(run)


def run_here(run: Run) -> None:
    """In this process, one task after the other."""
    init_worker(run.config.torch_threads)
    for args in run.priors:
        run.on_prior(build_prior_task(*args))
    for task in run.pending:
        run.on_result(run.run_task(task))


def run_pool(run: Run) -> None:
    """Spawn-based pool (no fork after torch/OpenMP threads exist). A worker that dies breaks the pool:
    the pool is rebuilt and its in-flight pairs are retried once, then recorded as errors."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")
    attempts: dict[str, int] = {}
    queue = list(run.pending)
    prior_jobs = list(run.priors)
    while queue or prior_jobs:
        slots = ctx.Queue()  # one embedding-cache slot per worker: no two processes write one cache
        for k in range(run.config.workers):
            slots.put(k)
        pool = ProcessPoolExecutor(
            run.config.workers,
            mp_context=ctx,
            initializer=_init_interruptible_pool_worker,
            initargs=(run.config.torch_threads, slots),
        )
        try:
            jobs, prior_jobs = prior_jobs, []  # a prior build never raises; a dead worker is not retried
            for fut in [pool.submit(build_prior_task, *args) for args in jobs]:
                run.on_prior(fut.result())
            futures = {pool.submit(run.run_task, t): t for t in queue}
            remaining = set(futures)
            while remaining:
                finished, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for fut in finished:
                    task = futures[fut]
                    run.on_result(fut.result())
                    queue.remove(task)
        except BrokenProcessPool:
            for task in list(queue):
                attempts[task.key] = attempts.get(task.key, 0) + 1
                if attempts[task.key] >= 2:
                    unit = "pair" if isinstance(task, PairTask) else "sequence"
                    run.on_result(
                        run.fail_task(task, f"worker process died (twice) while running this {unit}")
                    )
                    queue.remove(task)
        except BaseException:  # KeyboardInterrupt, SystemExit: stop now, not when the pairs in flight end
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)


def _init_interruptible_pool_worker(torch_threads: int, slots) -> None:
    """A pool worker ignores SIGINT: Ctrl-C reaches the whole process group, and a worker that raised
    KeyboardInterrupt mid-pair would hand the driver a broken pool (read as a crash and retried) instead of
    letting the driver stop the run."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    init_pool_worker(torch_threads, slots)


def _stop_pool(pool, grace_s: float = 5.0) -> None:
    """Cancels the queued pairs and terminates the workers (SIGTERM, then SIGKILL after ``grace_s``)
    without waiting for the pairs in flight: their results are discarded, a resume reruns them."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(grace_s)
        if process.is_alive():
            process.kill()
            process.join(grace_s)


def run_ray(run: Run) -> None:
    """The same tasks as Ray tasks (one CPU each) on the cluster at ``ray_address``."""
    try:
        import ray
    except ImportError as exc:
        raise BenchError("--ray-address needs ray: pip install 'igv[ray]'") from exc
    # The remote functions capture these locals, not ``run``: the driver's callbacks stay here.
    config, run_task = run.config, run.run_task
    if not ray.is_initialized():
        ray.init(address=config.ray_address, log_to_driver=False)

    @ray.remote(num_cpus=1)
    def remote_prior(args: tuple) -> dict[str, Any]:
        init_worker(config.torch_threads)
        return build_prior_task(*args)

    @ray.remote(num_cpus=1, max_retries=1)
    def remote_pair(task: PairTask) -> dict[str, Any]:
        init_worker(config.torch_threads)
        return run_task(task)

    waiting = [remote_prior.remote(args) for args in run.priors]
    try:
        for result in ray.get(waiting):
            run.on_prior(result)
        refs = {remote_pair.remote(t): t for t in run.pending}
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            task = refs[ready[0]]
            try:
                record = ray.get(ready[0])
            except Exception as exc:  # noqa: BLE001 - a lost worker or node is a failed pair, not a failed run
                record = run.fail_task(task, f"ray task failed: {type(exc).__name__}: {exc}")
            run.on_result(record)
    except BaseException:  # KeyboardInterrupt: the cluster must not go on computing pairs nobody records
        for ref in waiting:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - a task that already ended cannot be cancelled
                pass
        raise
