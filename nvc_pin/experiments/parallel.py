"""One map over independent trials: joblib on one machine or Dask on a cluster, same results.

Each trial is a pure function of its arguments (seeded from its index by the caller), and the
results come back in input order, so they do not depend on the backend or the worker count.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from ..exceptions import InvalidParameter

BACKENDS = ("joblib", "dask")


def parallel_map(fn: Callable, items: Sequence, jobs: int = 1, backend: str = "joblib",
                 scheduler: str | None = None, desc: str = "trials", progress: bool = True,
                 on_result: Callable[[int, object], None] | None = None) -> list:
    """``[fn(item) for item in items]`` in parallel, in input order, with a tqdm bar.

    Args:
        fn: a picklable function of one item.
        items: the trials' arguments.
        jobs: joblib worker processes (``1``: in this process); with Dask and no scheduler,
            the number of workers of the local cluster.
        backend: ``"joblib"`` or ``"dask"``.
        scheduler: Dask scheduler address (``tcp://host:8786``); ``None`` starts a
            ``distributed.LocalCluster`` for the duration of the call.
        desc: progress-bar label.
        progress: show the bar.
        on_result: called as ``on_result(index, result)`` as each trial finishes (any order),
            e.g. to log partial results of a long run.
    """
    from tqdm import tqdm

    if backend not in BACKENDS:
        raise InvalidParameter("backend", backend, f"one of {', '.join(BACKENDS)}")
    if int(jobs) != jobs or jobs < 1:
        raise InvalidParameter("jobs", jobs, "an integer >= 1")
    items = list(items)
    out: list = [None] * len(items)
    bar = tqdm(total=len(items), desc=desc, unit="trial", disable=not progress)

    def done(i, r):
        out[i] = r
        bar.update(1)
        if on_result is not None:
            on_result(i, r)

    try:
        if backend == "dask":
            _dask_map(fn, items, int(jobs), scheduler, done)
        elif jobs == 1:
            for i, it in enumerate(items):
                done(i, fn(it))
        else:
            from joblib import Parallel, delayed

            tasks = (delayed(_indexed)(fn, i, it) for i, it in enumerate(items))
            for i, r in Parallel(n_jobs=int(jobs), return_as="generator_unordered")(tasks):
                done(i, r)
        return out
    finally:
        bar.close()


def _indexed(fn, i, item):
    return i, fn(item)


def _dask_map(fn, items, jobs, scheduler, done):
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = client.map(fn, items, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            done(index[fut.key], fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
