"""Sweeps: local by default, on a Dask cluster given a scheduler, with the same results."""

import argparse
import time

import numpy as np
import pytest

from sourceseek.api import resolve_setup
from sourceseek.core.errors import ParameterError
from sourceseek.numeric.sweep import SchedulerError, add_scheduler_option, grid, sweep


@pytest.fixture(scope="module")
def members():
    """Initial conditions x omega0, with the washout at rest: some members escape."""
    setup = resolve_setup("esc", "quadratic")
    rng = np.random.default_rng(11)
    ics = np.column_stack([rng.uniform(-8, 8, 7), rng.uniform(-8, 8, 7), rng.uniform(0, 360, 7)])
    ics = np.vstack([ics, [(-7, 6, 90)]])
    ics, vals = grid(ics, omega0=[10.0, 30.0])
    params = dict(setup.params.values, **vals)
    return setup, ics, params


def test_grid_is_the_cartesian_product():
    ics, vals = grid([(1, 1, 0), (2, 0, 90)], omega0=[10, 100], k2=[5, 20, 40])
    assert ics.shape == (12, 3)
    combos = {(tuple(ic), w, k) for ic, w, k in zip(ics, vals["omega0"], vals["k2"],
                                                     strict=True)}
    assert len(combos) == 12


@pytest.mark.slow
def test_dask_cluster_gives_exactly_the_local_results(members):
    from distributed import LocalCluster

    setup, ics, params = members
    local = sweep(setup.compiled, ics, params, 10.0, samples=101, error_estimate=True)
    assert local.failures, "the fixture should contain an escaping member"
    assert (~local.ok).sum() < len(local)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        remote = sweep(setup.compiled, ics, params, 10.0, samples=101, error_estimate=True,
                       scheduler=cluster.scheduler_address, chunk_size=5)
    assert remote.solver["chunks"] == -(-len(ics) // 5)
    assert np.array_equal(local.x, remote.x, equal_nan=True)
    assert np.array_equal(local.error_estimate, remote.error_estimate, equal_nan=True)
    assert np.array_equal(local.p, remote.p) and np.array_equal(local.ics, remote.ics)
    assert sorted(local.failures) == sorted(remote.failures)
    for i, err in local.failures.items():
        other = remote.failures[i]
        assert (err.cause, err.time, err.state) == (other.cause, other.time, other.state)
    assert np.array_equal(np.asarray(local.solver["n_steps"]),
                          np.asarray(remote.solver["n_steps"]))


def test_unreachable_scheduler_is_one_clear_line(members):
    setup, ics, params = members
    start = time.perf_counter()
    with pytest.raises(SchedulerError) as exc:
        sweep(setup.compiled, ics[:2], params | {"omega0": params["omega0"][:2]}, 1.0,
              scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)
    msg = str(exc.value)
    assert "tcp://127.0.0.1:9" in msg and "\n" not in msg
    assert time.perf_counter() - start < 30


def test_only_dop853_goes_to_a_cluster(members):
    setup, ics, params = members
    with pytest.raises(ParameterError, match="in-process"):
        sweep(setup.compiled, ics, params, 1.0, method="cvodes", scheduler="tcp://127.0.0.1:9")


def test_local_sweep_is_integrate_batch(members):
    from sourceseek.numeric.simulate import integrate_batch

    setup, ics, params = members
    a = sweep(setup.compiled, ics, params, 2.0, samples=21)
    b = integrate_batch(setup.compiled, ics, params, 2.0, samples=21, threads=1)
    assert np.array_equal(a.x, b.x, equal_nan=True)


def test_scheduler_option(monkeypatch):
    p = argparse.ArgumentParser()
    add_scheduler_option(p)
    assert p.parse_args([]).scheduler is None
    assert p.parse_args(["--scheduler", "tcp://h:8786"]).scheduler == "tcp://h:8786"
    monkeypatch.setenv("SOURCESEEK_SCHEDULER", "tcp://env:1")
    q = argparse.ArgumentParser()
    add_scheduler_option(q)
    assert q.parse_args([]).scheduler == "tcp://env:1"


def test_stop_radius_stops_escaping_members_and_leaves_the_others(members):
    setup, ics, params = members
    R = 50.0
    plain = sweep(setup.compiled, ics, params, 10.0, samples=101)
    stopped = sweep(setup.compiled, ics, params, 10.0, samples=101, stop_radius=R,
                    stop_center=(0.0, 0.0))
    esc = [i for i, e in stopped.failures.items() if e.cause == "escaped"]
    assert esc, "the fixture should contain a member escaping beyond 50 m"
    assert stopped.solver["stop"] == {"radius_m": R, "center": [0.0, 0.0]}
    t = stopped.t
    for i in range(len(stopped)):
        if i not in esc:  # never beyond R: the same member as without the stop
            assert np.array_equal(stopped.x[i], plain.x[i], equal_nan=True)
            assert (i in stopped.failures) == (i in plain.failures)
            continue
        err = stopped.failures[i]
        assert np.hypot(*err.state[:2]) > R and "stop radius" in str(err)
        kept = t <= err.time
        assert np.array_equal(stopped.x[i, kept], plain.x[i, kept])
        assert np.isnan(stopped.x[i, ~kept]).all()
        # without the stop the member was beyond R later (at a sample, or when it failed)
        d = np.hypot(plain.x[i, :, 0], plain.x[i, :, 1])
        later = t[np.flatnonzero(d > R)]
        assert (later.size and later[0] >= err.time) or plain.failures[i].time >= err.time
    with pytest.raises(ParameterError, match="dop853"):
        sweep(setup.compiled, ics[:2], params | {"omega0": params["omega0"][:2]}, 1.0,
              method="cvodes", stop_radius=R, stop_center=(0.0, 0.0))
    with pytest.raises(ParameterError, match="stop_center"):
        sweep(setup.compiled, ics[:2], params | {"omega0": params["omega0"][:2]}, 1.0,
              stop_radius=R)


@pytest.mark.slow
def test_stop_radius_travels_to_the_cluster(members):
    from distributed import LocalCluster

    setup, ics, params = members
    kw = dict(samples=101, stop_radius=50.0, stop_center=(0.0, 0.0), error_estimate=True)
    local = sweep(setup.compiled, ics, params, 10.0, **kw)
    assert any(e.cause == "escaped" for e in local.failures.values())
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        remote = sweep(setup.compiled, ics, params, 10.0, scheduler=cluster.scheduler_address,
                       chunk_size=5, **kw)
    assert np.array_equal(local.x, remote.x, equal_nan=True)
    assert np.array_equal(local.error_estimate, remote.error_estimate, equal_nan=True)
    assert sorted(local.failures) == sorted(remote.failures)
    for i, err in local.failures.items():
        other = remote.failures[i]
        assert (err.cause, err.time, err.state) == (other.cause, other.time, other.state)
    assert remote.solver["stop"] == local.solver["stop"]


def test_local_sweep_with_a_stop_is_integrate_batch_with_it(members):
    from sourceseek.numeric.simulate import integrate_batch

    setup, ics, params = members
    kw = dict(samples=51, stop_radius=50.0, stop_center=(0.0, 0.0), error_estimate=True)
    a = sweep(setup.compiled, ics, params, 5.0, **kw)
    b = integrate_batch(setup.compiled, ics, params, 5.0, threads=1, **kw)
    assert any(e.cause == "escaped" for e in a.failures.values())
    assert np.array_equal(a.x, b.x, equal_nan=True)
    assert np.array_equal(a.error_estimate, b.error_estimate, equal_nan=True)
    for key in ("n_steps", "n_rhs", "n_rejected"):
        assert np.array_equal(a.solver[key], b.solver[key]), key
    assert {i: (e.cause, e.time, str(e)) for i, e in a.failures.items()} == \
        {i: (e.cause, e.time, str(e)) for i, e in b.failures.items()}
    assert a.solver["stop"] == b.solver["stop"]
