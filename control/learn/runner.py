"""Training the controller: every sample state, in this process or as one Dask task each.

    result = train(sim, settings, workers=2, checkpoint="ctl.ckpt.npz", resume=True)
    ctl = Controller.from_training(result)             # control.learn.controller

Dask: the SimGraph (without its MotionGraph) is scattered to every worker once; `local_cluster`
runs one single-threaded worker process per core with BLAS pinned to one thread (`BLAS_ENV`), or
any scheduler is used by address. The checkpoint is rewritten after every finished state, so
Ctrl-C (or a kill) loses at most the states in flight. Results do not depend on the number of
workers or on the order in which tasks finish.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

from mocap.errors import ConfigError

from ..sim.simgraph import SimGraph
from .checkpoints import TrainResult, fingerprint
from .sampling import SampleResult, train_sample
from .settings import TrainSettings


def _worker_task(sim: SimGraph, settings: TrainSettings, index: int) -> SampleResult:
    return train_sample(sim, settings, index)


BLAS_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}


def local_cluster(workers: int | None = None):
    """A dask LocalCluster: one single-threaded worker process per core, BLAS pinned to 1 thread.

    The worker processes are started with SIGINT ignored (a disposition they inherit), so a
    Ctrl-C at a terminal, which reaches the whole process group, interrupts only this process,
    which then shuts the cluster down; the workers do not die printing tracebacks.
    """
    import signal
    import threading

    from dask.distributed import LocalCluster

    n = workers or os.cpu_count() or 1
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        return LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            worker_dashboard_address=None,
            env=dict(BLAS_ENV),
            silence_logs=50,
        )
    finally:
        if main:
            signal.signal(signal.SIGINT, old)


def _connect(address: str, timeout: float = 20.0):
    """A dask Client of the scheduler at `address`; ConfigError when there is none to reach."""
    from dask.distributed import Client

    try:
        return Client(address, timeout=timeout)
    except (OSError, ValueError, TypeError, MemoryError) as exc:  # TimeoutError is an OSError
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"--scheduler {address}: cannot connect ({reason})") from None


def train(
    sim: SimGraph,
    settings: TrainSettings = TrainSettings(),  # noqa: B008 (frozen dataclass)
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoint: str | os.PathLike | None = None,
    resume: bool = False,
    progress: Callable[[SampleResult, TrainResult], None] | None = None,
    stop_after: int | None = None,
) -> TrainResult:
    """Train every sample state of `settings.budget` and return them in index order.

    workers: LocalCluster workers (default one per core); 0 runs in this process without Dask.
    scheduler: address of an existing Dask scheduler (overrides workers). checkpoint: written
    atomically after each finished state; resume=True starts from it (no state is redone).
    progress(result, so_far) is called after each state. stop_after: stop (checkpoint kept) after
    this many new states (for tests of --resume); the returned result is then incomplete.
    """
    result = None
    if resume:
        if checkpoint is None:
            raise ConfigError("--resume needs a checkpoint path")
        if Path(checkpoint).exists():
            result = TrainResult.load_checkpoint(checkpoint, settings, sim.checksum)
    if result is None:
        result = TrainResult.empty(settings, sim.checksum)
    todo = [int(i) for i in np.flatnonzero(~result.done)]
    if stop_after is not None:
        todo = todo[: max(int(stop_after), 0)]

    def finish(r: SampleResult) -> None:
        result.add(r)
        if checkpoint is not None:
            result.save_checkpoint(checkpoint)
        if progress is not None:
            progress(r, result)

    if not todo:
        return result
    if workers == 0 and scheduler is None:
        for i in todo:
            finish(train_sample(sim, settings, i))
        return result

    from dask.distributed import Client, as_completed

    cluster = None if scheduler else local_cluster(workers)
    client = _connect(scheduler) if scheduler else Client(cluster)
    try:
        # The workers roll out: they need the arrays, not the poses of the MotionGraph.
        sim_f = client.scatter(replace(sim, motion=None), broadcast=True)
        tag = fingerprint(settings, sim.checksum)[:12]
        futures = [
            client.submit(
                _worker_task, sim_f, settings, i, key=f"skulk-sample-{tag}-{i}", pure=False
            )
            for i in todo
        ]
        for fut in as_completed(futures):
            finish(fut.result())
    except BaseException:
        # Interrupted (Ctrl-C, SIGTERM) or failed: the checkpoint already holds every finished
        # state. Tasks still in flight then report to a client that is closing, which Dask's
        # scheduler logs as CRITICAL with a traceback: noise, not news, so shut down silently.
        with _logging_off():
            client.close()
            if cluster is not None:
                cluster.close()
        raise
    client.close()
    if cluster is not None:
        cluster.close()
    return result


@contextmanager
def _logging_off() -> Iterator[None]:
    """Every log record of every thread dropped while the block runs."""
    before = logging.root.manager.disable
    logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        logging.disable(before)
