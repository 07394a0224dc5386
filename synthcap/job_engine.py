"""Where a sweep's jobs (and ``synthcap generate --ray``'s shards) run: Ray, or plain processes.

:class:`Engine` runs functions as jobs that declare their CPUs and GPUs and may wait for other
jobs. With Ray each job is a Ray task (``num_cpus`` / ``num_gpus`` declared; the jobs it waits
for are passed as its dependencies, so Ray schedules the graph): ``address`` None starts a
local Ray instance on this machine (``num_cpus`` of it, default the available cores),
``"auto"`` or ``"HOST:PORT"`` / ``"ray://HOST:PORT"`` joins a running cluster (``ray start
--head`` on one node, ``ray start --address ...`` on the others; every node must see the same
paths: the repository, ``../shared`` and the output folder on a shared file system). A local
instance runs its workers at the driver's niceness (Ray's default, nice 15, would leave the
jobs a small share of a busy machine) and with the driver's environment (no ``runtime_env``).
``processes=True`` needs no Ray: a spawn process pool of this machine's cores, a job started
once the jobs it waits for are done. Either way results come back in completion order
(:meth:`Engine.as_completed`).

``ray`` is imported here only, when an engine starts: it takes a second to import and
``import synthcap`` (the env, the CLI's other commands) must not pay for it.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from tqdm import tqdm

from synthcap.errors import ConfigError, SynthcapError

_PR_SET_PDEATHSIG = 1


class JobError(SynthcapError):
    """A job failed: names the job and the cause (the job's own error message)."""


@dataclass
class Job:
    """A submitted job: its name and the Ray object ref or the pool's future (None until started)."""

    name: str
    fn: Callable
    args: tuple
    cpus: float
    gpus: float
    after: tuple["Job", ...] = ()
    handle: Any = None


def _process_init() -> None:
    # A pool worker dies with the sweep (a killed sweep must not leave workers writing takes).
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    os.environ["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")


def _call(fn: Callable, args: tuple, *dependencies: Any) -> Any:
    """A job's body in a Ray worker (the dependencies' results are only waited for)."""
    os.environ["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
    return fn(*args)


def _start_local_ray(ray: Any, num_cpus: int, tries: int = 2) -> None:
    """Start a local Ray instance of ``num_cpus`` CPUs, trying again once if it fails to start.

    Ray gives its raylet a fixed 30 s to register; on a machine busy with other work that can run
    out (Ray then raises a bare ``Exception``), and a second start usually succeeds.

    Raises:
        SynthcapError: it did not start in ``tries`` tries (the message gives Ray's reason and
            the way to run without Ray).
    """
    for attempt in range(1, tries + 1):
        try:
            # Ray runs its workers at nice 15 by default: on a busy machine the jobs (the sweep's whole work)
            # would get a small share of the CPUs beside the user's other processes; 0 keeps the driver's
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=True,
                     _system_config={"worker_niceness": 0})
            return
        except Exception as exc:  # Ray raises a bare Exception for a start-up timeout
            ray.shutdown()
            if attempt == tries:
                raise SynthcapError(f"a local Ray instance of {num_cpus} CPUs did not start in {tries} tries "
                                    f"({type(exc).__name__}: {exc}); if this machine is busy, rerun later, or run "
                                    f"the jobs in plain processes without Ray (synthcap sweep without --ray, --processes)") from exc


@dataclass
class Engine:
    """Runs jobs on Ray (``address``: None = a local instance, ``"auto"`` / an address = a
    cluster) or, with ``processes``, in a local spawn pool of ``num_cpus`` cores."""

    address: str | None = None
    processes: bool = False
    num_cpus: int | None = None
    _started: bool = field(default=False, init=False)
    _pool: ProcessPoolExecutor | None = field(default=None, init=False)
    _jobs: list[Job] = field(default_factory=list, init=False)

    @property
    def uses_ray(self) -> bool:
        """True unless the engine runs plain processes (``processes``)."""
        return not self.processes

    @property
    def cpus(self) -> int:
        """CPUs of the local instance or pool (a cluster's: its total)."""
        if self.uses_ray:
            import ray  # deferred: ray is heavy

            return int(ray.cluster_resources().get("CPU", 1))
        return self.num_cpus or len(os.sched_getaffinity(0))

    def __enter__(self) -> "Engine":
        if self.num_cpus is not None and self.num_cpus < 1:
            raise ConfigError(f"--cpus must be >= 1, got {self.num_cpus}")
        if self.processes:
            if self.address is not None:
                raise ConfigError("--processes runs on this machine: it takes no --ray address")
            self._pool = ProcessPoolExecutor(self.cpus, mp_context=mp.get_context("spawn"), initializer=_process_init)
            return self
        import ray  # deferred: ray is heavy (see the module doc)

        if not ray.is_initialized():
            if self.address is None:
                # a local instance's workers inherit this environment: a runtime_env would make Ray start a
                # worker of its own for the first job (seconds) instead of one of those it started with itself
                os.environ["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
                _start_local_ray(ray, self.num_cpus or len(os.sched_getaffinity(0)))
            else:
                if self.num_cpus is not None:
                    raise ConfigError("--cpus sizes a local Ray instance; a cluster has its own")
                ray.init(address=self.address, runtime_env={"env_vars": {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}})
            self._started = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=True)
            self._pool = None
        if self._started:
            import ray  # deferred: ray is heavy

            ray.shutdown()
            self._started = False

    def submit(self, name: str, fn: Callable, *args: Any, cpus: float = 1, gpus: float = 0,
               after: tuple[Job, ...] = ()) -> Job:
        """Run ``fn(*args)`` as a job needing ``cpus`` / ``gpus`` once the jobs ``after`` are done.

        Args:
            name: the job's name (in errors and Ray's dashboard).
            fn: an importable (module-level) function.
            *args: its arguments, picklable.
            cpus: the CPUs the job declares (Ray resources).
            gpus: the GPUs it declares (fractions allowed).
            after: the jobs that must finish first.

        Returns:
            The :class:`Job`.
        """
        job = Job(name, fn, args, cpus, gpus, tuple(after))
        if self.uses_ray:
            import ray  # deferred: ray is heavy

            remote = ray.remote(_call).options(num_cpus=cpus, num_gpus=gpus, name=name, max_retries=0)
            job.handle = remote.remote(fn, args, *(j.handle for j in after))
        elif not after:
            job.handle = self._pool.submit(fn, *args)
        self._jobs.append(job)
        return job

    def as_completed(self, jobs: list[Job] | None = None) -> Iterator[tuple[Job, Any]]:
        """``(job, result)`` as the jobs finish (``jobs``: those, default every submitted one).

        Raises:
            JobError: a job failed (its error's message), once the jobs running beside it are cancelled.
        """
        pending = list(self._jobs if jobs is None else jobs)
        try:
            while pending:
                yield from self._next(pending)
        except BaseException:
            self._cancel(pending)
            raise

    def _next(self, pending: list[Job]) -> Iterator[tuple[Job, Any]]:
        if self.uses_ray:
            import ray  # deferred: ray is heavy

            ready, _ = ray.wait([j.handle for j in pending], num_returns=1)
            job = next(j for j in pending if j.handle == ready[0])
            pending.remove(job)
            yield job, self._result(job, lambda: ray.get(ready[0]))
            return
        for job in pending:  # start the jobs whose dependencies are done
            if job.handle is None and all(d.handle is not None and d.handle.done() for d in job.after):
                job.handle = self._pool.submit(job.fn, *job.args)
        running = [j.handle for j in pending if j.handle is not None]
        done, _ = wait(running, return_when=FIRST_COMPLETED)
        for job in [j for j in pending if j.handle in done]:
            pending.remove(job)
            yield job, self._result(job, job.handle.result)

    @staticmethod
    def _result(job: Job, get: Callable[[], Any]) -> Any:
        try:
            return get()
        except SynthcapError as exc:
            cause = getattr(exc, "cause", None)  # a RayTaskError keeps the job's own exception
            raise JobError(f"{job.name}: {cause if isinstance(cause, BaseException) else exc}") from None
        except Exception as exc:  # a crash in a job (Ray wraps it; a dead pool process is BrokenProcessPool)
            cause = getattr(exc, "cause", None) or exc
            raise JobError(f"{job.name}: {type(cause).__name__}: {cause}") from exc

    def _cancel(self, pending: list[Job]) -> None:
        for job in pending:
            if job.handle is None:
                continue
            if self.uses_ray:
                import ray  # deferred: ray is heavy

                ray.cancel(job.handle, force=True)
            elif isinstance(job.handle, Future):
                job.handle.cancel()


def ray_bar_class():
    """Ray's tqdm (drawn by the driver of the Ray worker that makes it), announced when made:
    Ray leaves on screen a bar whose first message is its close (one that never moved)."""
    from ray.experimental.tqdm_ray import tqdm  # deferred: ray is heavy

    class AnnouncedBar(tqdm):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.refresh()

    return AnnouncedBar


def progress_bar(total: int, desc: str, ray_bars: bool, enabled: bool = True, position: int | None = None):
    """A tqdm bar of ``total`` steps labelled ``desc`` at line ``position`` (Ray's when ``ray_bars``:
    :func:`ray_bar_class`), or a disabled one when not ``enabled``."""
    if not enabled:
        return tqdm(total=total, desc=desc, disable=True)
    if ray_bars:
        return ray_bar_class()(total=total, desc=desc, position=position)
    return tqdm(total=total, desc=desc, position=position, leave=True)


__all__ = ["Engine", "Job", "JobError", "progress_bar", "ray_bar_class"]
