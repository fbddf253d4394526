"""Where trials run: in this process, on a local process pool, or as Ray tasks.

Every backend takes a list of jobs ``(Condition, TrialSeed)`` and yields each
:class:`TrialRecord` as its trial finishes (in completion order, so the driver can
store it at once). A trial is a pure function of its job, so the backends give the
same records for the same jobs; only ``wall_seconds`` differs.

Ray is an optional extra (``pip install -e '.[ray]'``) and is imported only by
:class:`RayBackend`.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
from collections.abc import Iterator, Sequence
from typing import Any, Protocol

from app.evaluation.trials import Condition, TrialRecord, TrialSeed, run_trial
from synergies.errors import FdmsError, FdmsRuntimeError, first_line

Job = tuple[Condition, TrialSeed]


class Backend(Protocol):
    name: str

    def run(self, jobs: Sequence[Job]) -> Iterator[TrialRecord]: ...


def _run_job(job: Job) -> TrialRecord:
    return run_trial(*job)


class SerialBackend:
    """One trial after another in this process (the baseline of bench/evaluate.py)."""

    name = "serial"

    def run(self, jobs: Sequence[Job]) -> Iterator[TrialRecord]:
        for job in jobs:
            yield _run_job(job)


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group; the driver alone handles it (it stops
    # the pool), so a worker does not die mid-trial with a traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolBackend:
    """A local process pool, one worker per core by default."""

    name = "pool"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1

    def run(self, jobs: Sequence[Job]) -> Iterator[TrialRecord]:
        if not jobs:
            return
        workers = min(self.workers, len(jobs))
        pool = multiprocessing.get_context("fork").Pool(workers, initializer=_ignore_sigint)
        try:
            # chunksize 1: a trial is ~0.1-5 s, far above the per-task overhead, and
            # records then arrive one by one as they finish.
            yield from pool.imap_unordered(_run_job, jobs, chunksize=1)
            pool.close()
        finally:
            pool.terminate()
            pool.join()


def _ray_trial(condition: Condition, trial: TrialSeed) -> TrialRecord:
    return run_trial(condition, trial)


class RayBackend:
    """Trials as Ray tasks (one CPU each) on a cluster.

    ``address``: ``auto`` (the cluster this machine belongs to, as ``ray start``
    made it), ``HOST:PORT`` or ``ray://HOST:PORT`` (a cluster's head), or ``local``
    (start a Ray instance in this process with ``workers`` CPUs). In a process that
    already has Ray initialised (a notebook, a test) that instance is used.
    """

    name = "ray"

    def __init__(self, address: str, workers: int | None = None) -> None:
        self.address = address
        self.workers = workers
        self.started_here = False
        self.cluster_cpus = 0

    def _ray(self) -> Any:
        try:
            import ray
        except ImportError:
            raise FdmsRuntimeError("--ray needs the ray package: pip install -e '.[ray]'") from None
        if not ray.is_initialized():
            # ray.init installs its own SIGTERM handler; keep the CLI's (SIGTERM stops a
            # sweep like Ctrl-C, with what it finished stored).
            previous_sigterm = signal.getsignal(signal.SIGTERM)
            try:
                if self.address == "local":
                    ray.init(
                        num_cpus=self.workers or os.cpu_count() or 1,
                        include_dashboard=False,
                        logging_level=logging.WARNING,
                    )
                else:
                    ray.init(address=self.address, logging_level=logging.WARNING)
            except ConnectionError as err:
                raise FdmsRuntimeError(f"--ray {self.address}: {first_line(err)}") from None
            except ValueError as err:
                # Ray's word on an address make_backend let through, or the client
                # extra missing for ray://: one line, not Ray's traceback.
                if "ray[client]" in str(err):
                    raise FdmsRuntimeError(
                        f"--ray {self.address}: a ray:// address needs Ray's client: "
                        "pip install 'ray[client]'"
                    ) from None
                raise FdmsError(f"--ray {self.address}: {first_line(err)}") from None
            finally:
                with contextlib.suppress(ValueError, TypeError):  # not the main thread
                    signal.signal(signal.SIGTERM, previous_sigterm)
            self.started_here = True
        self.cluster_cpus = int(ray.cluster_resources().get("CPU", 1))
        return ray

    def start(self) -> None:
        """Connect (or start the local instance) now, so progress rates leave it out."""
        self._ray()

    def run(self, jobs: Sequence[Job]) -> Iterator[TrialRecord]:
        if not jobs:
            return
        ray = self._ray()
        remote = ray.remote(num_cpus=1, max_retries=3)(_ray_trial)
        # A bounded window of tasks in flight: enough to keep every CPU busy, few
        # enough that an interrupted sweep has little to cancel.
        window = max(2 * self.cluster_cpus, 4)
        queue = list(jobs)
        queue.reverse()
        pending: list[Any] = []
        try:
            while queue or pending:
                while queue and len(pending) < window:
                    condition, trial = queue.pop()
                    pending.append(remote.remote(condition, trial))
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    yield ray.get(ref)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
            if self.started_here:
                ray.shutdown()


RAY_ADDRESSES = "auto, local, HOST:PORT or ray://HOST:PORT"


def check_ray_address(text: str) -> str:
    """``--ray ADDRESS`` stripped, or bad input naming it: checked here, before Ray is
    imported (it is an extra) and before the sweep's store is made."""
    address = text.strip()
    if address in ("auto", "local"):
        return address
    hostport = address.removeprefix("ray://")
    host, colon, port = hostport.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")  # [::1]:6379
    malformed = not host or any(c.isspace() or c == "/" for c in host)
    if malformed or not colon or not port.isdigit() or not 0 < int(port) < 65536:
        shown = text if text and text == address else repr(text)
        raise FdmsError(f"--ray {shown}: expected {RAY_ADDRESSES}")
    return address


def make_backend(ray_address: str | None, workers: int | None) -> Backend:
    if workers is not None and workers < 1:
        raise FdmsError(f"--workers {workers}: must be >= 1")
    if ray_address is not None:
        return RayBackend(check_ray_address(ray_address), workers)
    if workers == 1:
        return SerialBackend()
    return PoolBackend(workers)
