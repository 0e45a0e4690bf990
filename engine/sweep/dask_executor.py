"""Dask as the distributed engine of sweeps: an :class:`~.executors.Executor` over a ``distributed.Client``.

``DaskExecutor("tcp://host:port")`` sends the sweep's work units (:class:`~.sweep.Batch`) to an
existing Dask cluster; ``DaskExecutor()`` starts a local cluster of worker processes on
127.0.0.1 (closed with the executor). Each unit is one task (``client.map(run_batch, ...)``);
results come back as they finish. A worker process keeps the systems it compiled in its
module-level cache (:func:`~.sweep.run_batch`), keyed by the diagram's content and the
structural overrides, so it compiles a configuration once however many units of it it gets;
the unit carries the diagram's files, so workers need coordsim installed but not the diagram.

Security: the local cluster is private. It talks TLS with mutual authentication, using a
certificate and key generated for this executor and held only in this process's memory and
handed to its workers (``distributed.security.Security.temporary``); a client without them —
another user on the machine, or any process of this user that was not given them — cannot
connect, so cannot submit work. An external scheduler is reached with the security settings of
Dask's configuration (``distributed.comm.tls.*``, from ``~/.config/dask`` or ``DASK_*``
environment variables; see Dask's documentation on TLS), or with a ``security`` object given
here; an address ``tls://HOST:PORT`` needs such settings.

Failures: a task whose worker dies is rescheduled by the scheduler on another worker (up to
the cluster's ``distributed.scheduler.allowed-failures`` deaths per task; ``allowed_failures``
sets it for a local cluster); a task that raises is resubmitted ``retries`` times. What still
fails comes back as ``Completed.error``, which the sweep records as error rows and does not
store, so ``--resume`` runs it again.
"""
from __future__ import annotations

import contextlib
import os
import re
import uuid

from ..errors import DiagramError, Problem, SimulationError
from .executors import Completed, Executor


def private_security():
    """A ``distributed.Security`` with a freshly generated self-signed certificate and key, in
    memory only, requiring TLS with peer verification on every connection."""
    try:
        from distributed.security import Security

        return Security.temporary()
    except ImportError as exc:  # Security.temporary needs the 'cryptography' package
        raise SimulationError(f"a private Dask cluster needs the 'cryptography' package ({exc}); "
                              f"pip install 'cryptography'") from None


class DaskExecutor(Executor):
    """Run sweep units on a Dask cluster.

    ``scheduler``: address of an existing scheduler (``tcp://host:port``), or None for a
    local cluster of ``workers`` processes (default: all cores) with ``threads_per_worker``
    threads each. ``client``: an existing ``distributed.Client`` instead (not closed here).
    ``retries``: resubmissions of a task that raised. ``timeout``: seconds to reach the
    scheduler. ``security``: a ``distributed.Security`` for an external scheduler (default:
    Dask's configuration); a local cluster always gets its own private one."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None, *, retries: int = 3,
                 threads_per_worker: int = 1, allowed_failures: int = 3, timeout: float = 30.0, client=None,
                 security=None):
        import dask
        import distributed

        self.retries = max(0, int(retries))
        self._cluster = None
        self._own = client is None
        if client is not None:
            self.client = client
        elif scheduler:
            if not re.fullmatch(r"(?:[a-z]+://)?(?:\[[0-9a-fA-F:.]+\]|[^:/\s\[\]]+):\d{1,5}", str(scheduler)):
                raise DiagramError(Problem(None, f"--scheduler expects an address tcp://HOST:PORT (or HOST:PORT), "
                                                 f"got '{scheduler}'"))
            try:
                self.client = distributed.Client(scheduler, timeout=timeout, set_as_default=False,
                                                 **({"security": security} if security is not None else {}))
            except (OSError, TimeoutError) as exc:
                raise SimulationError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        else:
            n = max(1, int(workers or os.cpu_count() or 1))
            self.security = private_security()
            with dask.config.set({"distributed.scheduler.allowed-failures": int(allowed_failures)}):
                self._cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=threads_per_worker,
                                                         processes=True, host="127.0.0.1", scheduler_port=0,
                                                         protocol="tls://", security=self.security,
                                                         dashboard_address="127.0.0.1:0",
                                                         worker_dashboard_address="127.0.0.1:0")
            self.client = distributed.Client(self._cluster, security=self.security, set_as_default=False)
        self.address = self.client.scheduler.address

    @property
    def workers(self) -> int:
        """Threads of the cluster's workers now (the parallelism a sweep plans its units for)."""
        try:
            return max(1, sum(self.client.nthreads().values()))
        except Exception:  # noqa: BLE001 - an unreachable cluster plans for one
            return 1

    def map(self, fn, items):
        from distributed import as_completed

        items = list(items)
        if not items:
            return
        tag = uuid.uuid4().hex[:12]
        name = getattr(fn, "__name__", "task")
        keys = [f"coordsim-{name}-{tag}-{i}" for i in range(len(items))]
        futures = self.client.map(fn, items, key=keys, retries=self.retries, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures, loop=self.client.loop):
                i = index[fut.key]
                if fut.status == "finished":
                    try:
                        yield Completed(i, fut.result())
                    except Exception as exc:  # noqa: BLE001 - a result that cannot be fetched is that unit's error
                        yield Completed(i, error=exc)
                    continue
                try:
                    err = fut.exception()
                except BaseException as exc:  # noqa: BLE001 - a cancelled future raises instead of returning
                    err = exc
                yield Completed(i, error=err if isinstance(err, BaseException) else RuntimeError(str(err)))
        finally:  # an abandoned map (interrupted sweep) leaves nothing running on the cluster
            pending = [f for f in futures if not f.done()]
            if pending:
                with contextlib.suppress(Exception):  # closing down: nothing more to do
                    self.client.cancel(pending)

    def close(self) -> None:
        if self._own and getattr(self, "client", None) is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
