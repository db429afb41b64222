"""omr_freq.threads: one BLAS thread inside the decorated entry points, the caller's limit back
afterwards."""

from __future__ import annotations

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from omr_freq.threads import one_blas_thread


def _blas_threads() -> set[int]:
    return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}


def test_one_blas_thread_inside_and_restored_after() -> None:
    @one_blas_thread
    def inside() -> set[int]:
        return _blas_threads()

    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        assert inside() == {1}
        assert _blas_threads() == before


def test_a_users_thread_count_wins(monkeypatch) -> None:
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")

    @one_blas_thread
    def inside() -> set[int]:
        return _blas_threads()

    with threadpool_limits(limits=2, user_api="blas"):
        two = _blas_threads()  # what a limit of 2 gives on this machine
    if two == {1}:
        pytest.skip("this BLAS runs one thread at most here: a count of 2 cannot be seen")
    with threadpool_limits(limits=1, user_api="blas"):
        assert inside() == two
