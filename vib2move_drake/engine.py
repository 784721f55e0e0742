"""Where experiment tasks run: this process, a local Dask cluster, or an
existing Dask scheduler (``dask scheduler`` on one machine, ``dask worker``
on others with the project installed).

``distributed`` is imported when a cluster is first used, not at import:
it takes about 0.3 s that a single run (which imports the
experiment modules) does not need.
"""

from __future__ import annotations

import logging
import os

#: The topic on which workers report a running trial's simulated time.
PROGRESS_TOPIC = "vib2move-bench-progress"


class Engine:
    """Runs bench tasks: in this process (``workers=0``), on a local Dask
    cluster of ``workers`` processes with one thread each (default: one
    per CPU), or on the Dask scheduler at ``scheduler``
    ("tcp://HOST:PORT", workers started there with ``dask worker``).

    Use as a context manager; :meth:`map` runs the jobs.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None =
                 None, *, host: str = "127.0.0.1"):
        if workers is None:
            workers = os.cpu_count() or 1
        if workers < 0:
            raise ValueError(f"workers must be >= 0, got {workers}")
        self.workers = workers
        self.scheduler = scheduler
        self.host = host
        self.client = None
        self._cluster = None
        self._depth = 0

    @property
    def in_process(self) -> bool:
        return self.scheduler is None and self.workers == 0

    def describe(self) -> str:
        if self.scheduler:
            if self.client is None:
                return f"the workers of the scheduler at {self.scheduler}"
            n = len(self.client.scheduler_info()["workers"])
            return f"{n} workers of the scheduler at {self.scheduler}"
        if self.in_process:
            return "this process"
        return f"{self.workers} local worker processes"

    def __enter__(self):
        self._depth += 1
        if self.in_process or self._depth > 1:
            return self
        from distributed import Client, LocalCluster   # see the docstring
        if self.scheduler:
            self.client = Client(self.scheduler)
        else:
            self._cluster = LocalCluster(
                n_workers=self.workers, threads_per_worker=1,
                processes=True, host=self.host, dashboard_address=None,
                # The scheduler's HTTP server (always started) on a free
                # port of ``host``, not on 8787 of every interface.
                scheduler_kwargs={"dashboard_address": f"{self.host}:0"},
                silence_logs=logging.ERROR)
            self.client = Client(self._cluster)
        return self

    def __exit__(self, *exc):
        self._depth -= 1
        if self._depth > 0:
            return
        if self.client is not None:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        self.client = self._cluster = None

    def map(self, fn, jobs, *, on_result=None, on_progress=None,
            local_progress=None):
        """``fn(*job)`` for each job; results in the order of ``jobs``.
        ``on_result(i, result)`` is called as each finishes (in this
        process); ``on_progress(message)`` with each PROGRESS_TOPIC
        message of the workers.  In this process, ``local_progress(i)``
        makes the ``progress`` callback of job i (passed as keyword)."""
        jobs = list(jobs)
        results = [None] * len(jobs)
        if self.in_process:
            for i, job in enumerate(jobs):
                kwargs = {}
                if local_progress is not None:
                    kwargs["progress"] = local_progress(i)
                results[i] = fn(*job, **kwargs)
                if on_result:
                    on_result(i, results[i])
            return results
        from distributed import as_completed           # see the docstring
        handler = None
        if on_progress is not None:
            def handler(event):
                on_progress(event[1])
            self.client.subscribe_topic(PROGRESS_TOPIC, handler)
        try:
            futures = {self.client.submit(fn, *job, pure=False, retries=1):
                       i for i, job in enumerate(jobs)}
            for future in as_completed(futures):
                i = futures[future]
                results[i] = future.result()
                future.release()
                if on_result:
                    on_result(i, results[i])
        finally:
            if handler is not None:
                self.client.unsubscribe_topic(PROGRESS_TOPIC)
        return results
