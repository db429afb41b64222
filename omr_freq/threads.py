"""One BLAS thread for the toolkit's work: its matrices are small.

Every matrix the toolkit hands to BLAS/LAPACK is a loop's or an observer's (at most a few dozen
states). On such sizes a threaded BLAS only costs: on a 2-core machine whose other core is busy
(a campaign's workers, a second job), scipy's ``expm`` of SESO's 4 x 4 ZOH matrix took a median
8.0 ms with OpenBLAS's two threads against 11 us with one, and the report's discretizations
spent 8 s there. The command line and the campaign workers therefore run with one BLAS thread
(:func:`limit_blas_threads`), and the long library entry points do while they run
(:func:`one_blas_thread`, a decorator; the caller's setting comes back on return). A user's own
``OPENBLAS_NUM_THREADS`` (or ``MKL_``/``BLIS_NUM_THREADS``) wins: it is the limit used everywhere
instead of 1.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import wraps
from typing import ParamSpec, TypeVar

from threadpoolctl import threadpool_limits

__all__ = ["BLAS_VARIABLES", "limit_blas_threads", "one_blas_thread"]

P = ParamSpec("P")
R = TypeVar("R")

#: The variables a BLAS reads when it loads (a spawned worker's); the user's values are kept.
BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def _limit() -> int:
    """The user's thread count if a variable of :data:`BLAS_VARIABLES` sets one, else 1."""
    for name in BLAS_VARIABLES:
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            return int(value)
    return 1


def limit_blas_threads() -> None:
    """Limit this whole process, and the processes it spawns, to one BLAS thread (the user's
    count if set): a command-line run, a campaign worker."""
    limit = _limit()
    for name in BLAS_VARIABLES:
        os.environ.setdefault(name, str(limit))
    threadpool_limits(limits=limit, user_api="blas")


def one_blas_thread(fn: Callable[P, R]) -> Callable[P, R]:
    """Run ``fn`` with one BLAS thread (the user's count if set), the caller's limit restored on
    return (threadpoolctl's context: calls overlapping in several threads each restore what
    they found)."""

    @wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with threadpool_limits(limits=_limit(), user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper
