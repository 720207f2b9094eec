"""simulate_many/sweep on an Executor: a process pool, and a Dask LocalCluster with real scheduler
and worker processes on loopback (started here). Results equal the in-process run."""

from __future__ import annotations

import concurrent.futures
import pickle

import numpy as np
import pytest

import usvdyn


def scenarios(n: int) -> list[usvdyn.Scenario]:
    return [
        usvdyn.Scenario.paper(
            name=f"s{i}",
            duration=1.0,
            disturbance=usvdyn.GaussMarkovDisturbance(seed=i, h_m=20.0, sigma=(15.0, 15.0, 2.0)),
        )
        for i in range(n)
    ]


def assert_same(a: list[usvdyn.Run | usvdyn.RunFailure], b: list[usvdyn.Run | usvdyn.RunFailure]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert type(x) is type(y)
        if isinstance(x, usvdyn.Run) and isinstance(y, usvdyn.Run):
            assert x.scenario == y.scenario
            for name in usvdyn.Run.ARRAYS:
                assert np.array_equal(getattr(x, name), getattr(y, name)), name
            assert x.metrics() == y.metrics()
        else:
            assert isinstance(x, usvdyn.RunFailure) and isinstance(y, usvdyn.RunFailure)
            assert type(x.error) is type(y.error) and str(x.error) == str(y.error)


def test_errors_pickle_with_their_attributes() -> None:
    e = usvdyn.ConstraintViolation("msg", "z1[2]", 0.059, 0.1402, 0.14)
    back = pickle.loads(pickle.dumps(e))
    assert (back.signal, back.t, back.value, back.bound, str(back)) == ("z1[2]", 0.059, 0.1402, 0.14, "msg")
    f = pickle.loads(pickle.dumps(usvdyn.InvalidParameterError("m", "controller.k1[0]", "nan", "finite")))
    assert f.field == "controller.k1[0]" and isinstance(f, ValueError)


def test_process_pool_matches_in_process() -> None:
    items = [
        *scenarios(7),
        usvdyn.Scenario.paper(duration=1.0, controller=usvdyn.BacksteppingController(barrier="strict")),
    ]
    local = usvdyn.simulate_many(items)
    calls: list[int] = []
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
        remote = usvdyn.simulate_many(items, executor=pool, chunk_size=3, progress=lambda d, t: calls.append(d))
    assert_same(local, remote)
    assert isinstance(remote[-1], usvdyn.RunFailure)
    assert calls[-1] == len(items)


def test_bad_executor_is_refused() -> None:
    with pytest.raises(ValueError, match="executor"):
        usvdyn.simulate_many(scenarios(1), executor="dask://localhost")  # type: ignore[arg-type]


def test_dask_local_cluster_matches_in_process() -> None:
    import distributed  # the `dask` extra, installed by the README's test command

    items = scenarios(50)
    local = usvdyn.simulate_many(items, record="metrics")
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=40,
    )
    try:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            done: list[int] = []
            remote = usvdyn.simulate_many(
                items, record="metrics", executor=client.get_executor(), progress=lambda d, t: done.append(d)
            )
            table = usvdyn.sweep(
                usvdyn.Scenario.paper(duration=1.0), {"controller.k2[0]": [0.4, 1.0]}, executor=client.get_executor()
            )
    finally:
        cluster.close()
    assert_same(local, remote)
    assert done[-1] == 50
    assert [r["controller.k2[0]"] for r in table] == [0.4, 1.0] and all(r["ok"] for r in table)
