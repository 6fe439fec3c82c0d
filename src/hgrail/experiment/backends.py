"""Where runs execute: worker processes on this machine (``local``) or a Ray cluster (``ray``).

A backend only schedules. Every task is :func:`~hgrail.experiment.worker.execute`, which starts a run
or continues it from its checkpoint, so a run's files depend neither on the backend nor on the number of
workers, nor on whether a lost worker was retried: a retried run simply resumes from its last checkpoint.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import queue as queue_mod
from collections import Counter
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Protocol

from ..config import ExperimentConfig
from .layout import ExperimentError
from .worker import execute, execute_with_tensorboard

__all__ = ["Task", "Backend", "LocalBackend", "RayBackend", "make_backend", "default_jobs", "BACKENDS"]

Task = tuple[ExperimentConfig, Path]  #: a run's config and its folder
OnProgress = Callable[[int, dict[str, Any]], None]  #: (task index, Run.progress())
OnDone = Callable[[int, str], None]  #: (task index, "ran" | "resumed" | "skipped")


class Backend(Protocol):
    """Runs every task to its end, reporting progress and completions by task index."""

    def run(self, tasks: list[Task], checkpoint_every: int, on_progress: OnProgress, on_done: OnDone) -> None: ...


def _drain(progress: Any, on_progress: OnProgress) -> None:
    while True:
        try:
            key, p = progress.get_nowait()
        except queue_mod.Empty:
            return
        on_progress(key, p)


def _lost(label: str, retries: int) -> ExperimentError:
    return ExperimentError(f"run {label} lost its worker {retries + 1} times (out of memory or killed?); "
                           "its checkpoint is kept: run the same command again to resume it")


class LocalBackend:
    """A ``spawn`` process pool on this machine, one run per process.

    Never fork: a GL context or threads in the parent would be copied into the workers. When a worker
    dies (SIGKILL, out of memory) the pool breaks; the runs it held are resubmitted, each at most
    ``retries`` times, and continue from their checkpoints. ``task`` is what a worker runs (tests inject
    failures through it).
    """

    def __init__(self, jobs: int, retries: int = 2, task: Callable[..., str] = execute) -> None:
        self.jobs, self.retries, self.task = max(1, jobs), retries, task

    def run(self, tasks: list[Task], checkpoint_every: int, on_progress: OnProgress, on_done: OnDone) -> None:
        ctx = mp.get_context("spawn")
        todo, attempts = dict(enumerate(tasks)), Counter[int]()
        with ctx.Manager() as manager:
            progress = manager.Queue()
            ours = set(mp.active_children())  # the manager: it must outlive the pools
            while todo:
                pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=ctx)
                try:
                    futures: dict[Future, int] = {
                        pool.submit(self.task, c, folder, checkpoint_every, progress, key): key
                        for key, (c, folder) in todo.items()}
                    self._collect(futures, todo, attempts, progress, on_progress, on_done)
                except BaseException:  # Ctrl-C, SIGTERM, an error: stop the workers now, not at their end
                    for child in set(mp.active_children()) - ours:
                        child.terminate()
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
                pool.shutdown()

    def _collect(self, futures: dict[Future, int], todo: dict[int, Task], attempts: Counter[int], progress: Any,
                 on_progress: OnProgress, on_done: OnDone) -> None:
        """Report runs as they end, until all ended or the pool broke (a worker died)."""
        started: set[int] = set()  # runs that reached a worker (their first progress message)

        def seen(key: int, p: dict[str, Any]) -> None:
            started.add(key)
            on_progress(key, p)

        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            _drain(progress, seen)
            if any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                wait(pending)  # every other run of the pool ends now, finished or broken
                done, pending = done | pending, set()
                _drain(progress, seen)
            broken = [futures[f] for f in done if isinstance(f.exception(), BrokenProcessPool)]
            for f in done:
                if futures[f] not in broken:
                    key = futures[f]
                    status = f.result()  # a run's own error (a bad checkpoint, say) propagates
                    del todo[key]
                    on_done(key, status)
            # Charge the lost worker to the runs that were running, not to those still queued (all of
            # them if none had started: the pool itself failed). Charged runs resume from checkpoints.
            for key in [k for k in broken if k in started] or broken:
                attempts[key] += 1
                if attempts[key] > self.retries:
                    raise _lost(str(todo[key][1]), self.retries)


class RayBackend:
    """Ray tasks, one run per task (1 CPU each), on the cluster at ``address`` or a local one.

    Ray retries a task whose worker process died (``max_retries``); the retried task resumes from the
    run's checkpoint. Every node must have hgrail installed, and share the output folder (a network
    file system on a real cluster).
    """

    def __init__(self, jobs: int, address: str | None = None, retries: int = 2,
                 task: Callable[..., str] = execute) -> None:
        self.jobs, self.address, self.retries, self.task = max(1, jobs), address, retries, task

    def run(self, tasks: list[Task], checkpoint_every: int, on_progress: OnProgress, on_done: OnDone) -> None:
        ray = import_ray(private_cluster=not self.address)
        started = self._init(ray)
        try:
            self._run(ray, tasks, checkpoint_every, on_progress, on_done)
        finally:
            if started:
                ray.shutdown()

    def _init(self, ray: Any) -> bool:
        if ray.is_initialized():
            return False
        if self.address:
            try:
                ray.init(address=self.address, log_to_driver=False, logging_level=logging.WARNING)
            except Exception as err:  # Ray raises ConnectionError, ValueError, RuntimeError... by case
                first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
                raise ExperimentError(f"cannot use the Ray cluster at {self.address} ({first}); "
                                      "check --address, or omit it to start a local cluster") from None
        else:
            ray.init(num_cpus=self.jobs, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
        return True

    def _run(self, ray: Any, tasks: list[Task], checkpoint_every: int, on_progress: OnProgress,
             on_done: OnDone) -> None:
        mailbox = ray.remote(num_cpus=0)(_Mailbox).remote()
        progress = _RayProgress(mailbox)
        remote = ray.remote(num_cpus=1, max_retries=self.retries, retry_exceptions=False)(self.task)
        # The task name becomes the worker's process title (``ray::hgrail-...``): visible in ps/top.
        refs = {remote.options(name=f"hgrail-{c.system}-seed{c.seed}").remote(c, folder, checkpoint_every,
                                                                            progress, key): key
                for key, (c, folder) in enumerate(tasks)}
        try:
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1, timeout=0.5)
                for key, p in ray.get(mailbox.take.remote()):
                    on_progress(key, p)
                for ref in done:
                    key = refs.pop(ref)
                    on_done(key, self._result(ray, ref, tasks[key]))
        except BaseException:
            for ref in refs:
                ray.cancel(ref, force=True)
            raise

    def _result(self, ray: Any, ref: Any, task: Task) -> str:
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as err:  # the run's own error (a bad checkpoint, say): unwrap it
            raise err.cause from None
        except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError):
            raise _lost(str(task[1]), self.retries) from None
        except ray.exceptions.RayError as err:  # out of memory, a lost object...: the run can be resumed
            raise ExperimentError(f"run {task[1]} failed on Ray ({type(err).__name__}); its checkpoint is kept: "
                                  "run the same command again to resume it") from None


class _Mailbox:
    """A Ray actor collecting progress messages until the driver takes them."""

    def __init__(self) -> None:
        self.items: list = []

    def put(self, item: Any) -> None:
        self.items.append(item)

    def take(self) -> list:
        items, self.items = self.items, []
        return items


class _RayProgress:
    """The ``progress.put`` of :func:`execute`, fire and forget. A task blocked in ``ray.get`` would lend
    its CPU to another task, so waiting on a queue would start more runs at once than there are CPUs."""

    def __init__(self, mailbox: Any) -> None:
        self.mailbox = mailbox

    def put(self, item: Any) -> None:
        self.mailbox.put.remote(item)


def import_ray(private_cluster: bool = True) -> Any:
    """Ray, or a one-line error naming the extra to install.

    A private local cluster needs no token authentication; Ray >= 2.61 reads that setting when it is
    imported, so it is set before the import.
    """
    if private_cluster:
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    try:
        import ray
    except ImportError:
        raise ExperimentError("--backend ray needs Ray: pip install 'hgrail[ray]'") from None
    return ray


BACKENDS = ("local", "ray")


def make_backend(name: str, jobs: int, address: str | None = None, tensorboard: bool = False) -> Backend:
    """The backend called ``name``; ``address`` only applies to Ray; ``tensorboard``: every run also writes
    TensorBoard event files."""
    task = execute_with_tensorboard if tensorboard else execute
    if name == "local":
        if address:
            raise ExperimentError("--address needs --backend ray")
        return LocalBackend(jobs, task=task)
    if name == "ray":
        return RayBackend(jobs, address, task=task)
    raise ExperimentError(f"unknown backend {name!r}; use one of {', '.join(BACKENDS)}")


def default_jobs() -> int:
    """One worker per usable core."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
