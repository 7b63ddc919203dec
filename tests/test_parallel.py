"""The scheduler and executor: options, process pools, thread lanes, the last-opened cache;
the bytes of parallel builds are checked in tests/build/test_build_parallel.py."""

from __future__ import annotations

import gc
import pickle
import threading
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from bearing_data.cli import app
from bearing_data.collector import GC_GEN0_THRESHOLD
from bearing_data.errors import ImageReadError, ParameterError, RecipeError, WorkerError
from bearing_data.parallel import (
    Executor,
    LastOpened,
    Scheduler,
    default_workers,
    early_start,
    executor,
    thread_safe,
)

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "recipes" / "demo.yaml"


def _square(x: int) -> int:
    if x < 0:
        raise ParameterError(f"x is {x}", "give x >= 0")
    return x * x


def test_scheduler_checks_its_options() -> None:
    with pytest.raises(ParameterError, match="--workers is -1"):
        Scheduler(workers=-1)
    with pytest.raises(ParameterError, match="--scheduler is 'ray'"):
        Scheduler(kind="ray")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="needs --scheduler dask"):
        Scheduler(address="tcp://localhost:8786")
    assert Scheduler(workers=3).n_workers == 3


def test_default_workers_reads_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BEARING_DATA_WORKERS", "5")
    assert default_workers() == 5
    assert Scheduler().n_workers == 5
    monkeypatch.setenv("BEARING_DATA_WORKERS", "many")
    with pytest.raises(ParameterError, match="BEARING_DATA_WORKERS is 'many'"):
        default_workers()
    monkeypatch.setenv("BEARING_DATA_THREADS", "3")
    assert Scheduler(workers=1).lanes == 3
    assert Scheduler(workers=1, threads=2).lanes == 2  # the argument wins
    monkeypatch.setenv("BEARING_DATA_THREADS", "two")
    with pytest.raises(ParameterError, match="BEARING_DATA_THREADS is 'two'"):
        Scheduler(workers=1)


def test_cli_rejects_a_malformed_threads_variable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BEARING_DATA_THREADS", "two")
    out = tmp_path / "x"
    res = CliRunner().invoke(app, ["build", str(DEMO), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 2, res.output
    assert "BEARING_DATA_THREADS is 'two'" in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_user_errors_survive_pickling() -> None:
    """Errors raised in a worker process reach the parent with class, text and exit code."""
    for err in (
        ImageReadError("a.jpg", "truncated"),
        RecipeError("grid.tile_size is 0", "give a positive size"),
        WorkerError("a worker died"),
    ):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err)
        assert str(back) == str(err) and back.exit_code == err.exit_code


def test_pool_keeps_task_order_and_reraises_user_errors() -> None:
    done: list[int] = []
    with executor(Scheduler(workers=2)) as ex:
        assert ex.map(_square, list(range(20)), lambda i, _r: done.append(i)) == [
            i * i for i in range(20)
        ]
        with pytest.raises(ParameterError, match="x is -3"):
            ex.map(_square, [1, 2, -3, 4])
    assert sorted(done) == list(range(20))


def _pid(_x: int) -> int:
    import os

    return os.getpid()


def _workers() -> set[int]:
    import multiprocessing

    return {p.pid for p in multiprocessing.active_children() if p.pid is not None}


def test_early_start_hands_its_workers_to_the_first_executor() -> None:
    """The workers started early run the units of the scheduler's first executor (no second
    pool); a later executor starts its own; workers no executor took stop with the block."""
    import time

    sched = Scheduler(workers=2)
    before = _workers()
    with early_start(sched, "json"):
        started = _workers() - before
        assert len(started) == 2
        with executor(sched) as ex:
            assert set(ex.map(_pid, list(range(8)))) <= started
        with executor(sched) as ex:
            assert not set(ex.map(_pid, list(range(8)))) & started
    with early_start(sched, "json"):
        unused = _workers() - before
        assert len(unused) == 2
    deadline = time.monotonic() + 60
    while _workers() & unused and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _workers() & unused
    with early_start(Scheduler(workers=1), "json"):  # nothing to start with one worker
        assert _workers() == before


def test_early_workers_no_executor_took_are_terminated(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A command that fails before its first unit does not wait for its early workers'
    imports: they are terminated when the block ends (here an import that would take 60 s)."""
    import time

    (tmp_path / "slow_warm_module.py").write_text("import time\ntime.sleep(60)\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers get this sys.path
    before = _workers()
    unused: set[int] = set()

    def fail_before_the_first_unit() -> None:
        with early_start(Scheduler(workers=2), "slow_warm_module"):
            unused.update(_workers() - before)
            raise RuntimeError("a user error found before the first unit")

    with pytest.raises(RuntimeError, match="user error"):
        fail_before_the_first_unit()
    assert len(unused) == 2
    deadline = time.monotonic() + 20
    while _workers() & unused and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _workers() & unused


def _opencv_threads(_task: int) -> int:
    import cv2

    return int(cv2.getNumThreads())


def test_one_thread_asked_holds_opencv_to_one_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    """``threads=1`` (``$BEARING_DATA_THREADS=1``) runs the units inline on one thread, with
    OpenCV's own threads held to one too (a warp otherwise splits its rows over every core),
    and OpenCV's setting is given back when the executor ends."""
    import cv2

    import bearing_data.scheduler as scheduler_module

    monkeypatch.setattr(scheduler_module, "available_cores", lambda: 4)
    assert Scheduler(workers=1, threads=1).one_thread
    assert not Scheduler(workers=1, threads=2).one_thread
    assert not Scheduler(workers=2, threads=1).one_thread
    saved = cv2.getNumThreads()
    cv2.setNumThreads(3)
    try:
        with executor(Scheduler(workers=1, threads=1)) as ex:
            assert ex.map(_opencv_threads, [0, 1, 2]) == [1, 1, 1]
        assert cv2.getNumThreads() == 3
    finally:
        cv2.setNumThreads(saved)


def test_pending_is_ready_once_every_pooled_unit_has_ended() -> None:
    import time

    with executor(Scheduler(workers=2)) as ex:
        pending = ex.submit(_square, list(range(6)))
        deadline = time.monotonic() + 60
        while not pending.ready() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pending.ready()
        assert pending.results() == [i * i for i in range(6)]
    inline = Executor(Scheduler(workers=1)).submit(_square, [2, 3])
    assert not inline.ready()  # inline units run only when collected
    assert inline.results() == [4, 9]
    assert Executor(Scheduler(workers=1)).submit(_square, []).ready()


def test_inline_executor_runs_in_this_process() -> None:
    ex = Executor(Scheduler(workers=1))
    assert ex.map(_square, [3]) == [9] and ex._pool is None and ex._lanes is None


@thread_safe
def _lane_square(x: int) -> tuple[int, str, int]:
    import cv2

    return _square(x), threading.current_thread().name, cv2.getNumThreads()


def test_lanes_count() -> None:
    assert Scheduler(workers=1, threads=3).lanes == 3
    assert Scheduler(workers=2, threads=3).lanes == 1  # the processes are the parallelism
    assert Scheduler(workers=1, kind="dask").lanes == 1
    assert 1 <= Scheduler(workers=1).lanes <= 4
    with pytest.raises(ParameterError, match="threads is -1"):
        Scheduler(threads=-1)


def test_thread_safe_units_run_on_lanes_in_task_order() -> None:
    import cv2

    before = cv2.getNumThreads()
    with executor(Scheduler(workers=1, threads=2)) as ex:
        out = ex.map(_lane_square, list(range(30)))
        assert [r[0] for r in out] == [i * i for i in range(30)]
        assert {r[1].split("_")[0] for r in out} == {"bearing-unit"}
        assert {r[2] for r in out} == {1}  # OpenCV's own threads are off while lanes run
        with pytest.raises(ParameterError, match="x is -3"):
            ex.map(_lane_square, [1, 2, -3, 4])
        # An unmarked unit still runs inline, in this thread.
        assert ex.map(_square, [2, 3]) == [4, 9]
    assert cv2.getNumThreads() == before
    with executor(Scheduler(workers=1, threads=1)) as ex:
        assert {r[1] for r in ex.map(_lane_square, [1, 2])} == {threading.current_thread().name}


@thread_safe
def _gc_settings(_x: int) -> tuple[int, int]:
    return gc.get_threshold()[0], gc.get_freeze_count()


def test_lanes_relax_the_cycle_collector_and_restore_it() -> None:
    before = gc.get_threshold()
    assert gc.get_freeze_count() == 0
    with executor(Scheduler(workers=1, threads=2)) as ex:
        seen = ex.map(_gc_settings, [1, 2, 3])
    assert {t for t, _ in seen} == {max(before[0], GC_GEN0_THRESHOLD)}
    assert all(frozen > 0 for _, frozen in seen)  # the heap that existed is out of its sight
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == 0


def test_lanes_leave_a_callers_frozen_objects_frozen() -> None:
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        with executor(Scheduler(workers=1, threads=2)) as ex:
            ex.map(_gc_settings, [1])
        # not unfrozen behind the caller's back (unfreeze empties the permanent generation; a
        # few frozen objects of earlier tests may still die by reference count meanwhile)
        assert gc.get_freeze_count() >= frozen - 100
    finally:
        gc.unfreeze()


def test_pool_worker_warm_up_relaxes_the_collector() -> None:
    from bearing_data.parallel import _warm

    before = gc.get_threshold()
    try:
        _warm("json")
        assert gc.get_threshold()[0] == max(before[0], GC_GEN0_THRESHOLD)
        assert gc.get_freeze_count() > 0
    finally:
        gc.set_threshold(*before)
        gc.unfreeze()


def test_last_opened_discard_keeps_another_key() -> None:
    made: list[str] = []
    cache: LastOpened[str, str] = LastOpened(lambda k: made.append(k) or k.upper())
    assert cache.get("a") == "A"
    cache.discard("b")
    assert cache.get("a") == "A" and made == ["a"]
    cache.discard("a")
    assert cache.get("a") == "A" and made == ["a", "a"]


def test_cli_rejects_a_bad_scheduler(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        app, ["build", str(DEMO), "--out", str(tmp_path / "x"), "--scheduler", "ray"]
    )
    assert res.exit_code == 2
    assert "--scheduler is 'ray'" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "x").exists()


def _numpy_switch() -> Any:
    try:
        from numpy._core.multiarray import _set_madvise_hugepage
    except ImportError:  # numpy 1.x
        from numpy.core.multiarray import _set_madvise_hugepage
    return _set_madvise_hugepage


def _huge_pages(_task: int = 0) -> bool:
    """numpy's huge-page advice in the process that runs this (read by setting it back)."""
    switch = _numpy_switch()
    on = bool(switch(True))
    switch(on)
    return on


@pytest.mark.parametrize("scheduler", [Scheduler(workers=1, threads=1), Scheduler(workers=2)])
def test_units_run_with_numpy_off_huge_pages(
    monkeypatch: pytest.MonkeyPatch, scheduler: Scheduler
) -> None:
    """Inline units and pool workers allocate without numpy's huge-page advice, and this
    process gets its own setting back when the executor ends."""
    switch = _numpy_switch()
    monkeypatch.delenv("NUMPY_MADVISE_HUGEPAGE", raising=False)
    saved = switch(True)
    try:
        with executor(scheduler) as ex:
            assert ex.map(_huge_pages, [0, 1, 2]) == [False, False, False]
        assert _huge_pages()
    finally:
        switch(saved)


def test_a_users_huge_page_setting_is_left_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    switch = _numpy_switch()
    monkeypatch.setenv("NUMPY_MADVISE_HUGEPAGE", "1")
    saved = switch(True)
    try:
        with executor(Scheduler(workers=1, threads=1)) as ex:
            assert ex.map(_huge_pages, [0]) == [True]
    finally:
        switch(saved)


def test_dask_workers_with_other_library_versions_are_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The cluster's workers (fresh processes) report every distribution; this process is made
    to miss pandas: the executor refuses the cluster, naming the worker and the library."""
    pytest.importorskip("distributed")
    from bearing_data import provenance
    from bearing_data.errors import SoftwareMismatchError

    real = provenance.software_versions()
    assert executor_squares(Scheduler(workers=1, kind="dask")) == [0, 1, 4]
    kept = tuple(group for group in provenance.DISTRIBUTIONS if group != ("pandas",))
    monkeypatch.setattr(provenance, "DISTRIBUTIONS", kept)
    with pytest.raises(SoftwareMismatchError) as err:
        executor_squares(Scheduler(workers=1, kind="dask"))
    message = str(err.value)
    assert "Dask worker tcp://" in message
    assert f"runs pandas {real['pandas']}, this process (none)" in message


def executor_squares(scheduler: Scheduler) -> list[int]:
    with executor(scheduler) as ex:
        return list(ex.map(_square, [0, 1, 2]))
