"""One BLAS thread for the toolkit's work: its matrices are small.

Every matrix the toolkit hands to BLAS/LAPACK is a loop's or an observer's (at most a few dozen
states). On such sizes a threaded BLAS only costs: on a 2-core machine whose other core is busy
(a campaign's workers, a second job), scipy's ``expm`` of SESO's 4 x 4 ZOH matrix took a median
8.0 ms with OpenBLAS's two threads against 11 us with one, and the report's discretizations
spent 8 s there. The command line, the campaign workers and the long library entry points
(:func:`one_blas_thread` as a decorator) therefore run with one BLAS thread; the caller's own
setting is restored on return, so a user's process keeps its threads for its own work.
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


def limit_blas_threads() -> None:
    """Limit this whole process, and the processes it spawns, to one BLAS thread (a command-line
    run, a campaign worker)."""
    for name in BLAS_VARIABLES:
        os.environ.setdefault(name, "1")
    threadpool_limits(limits=1, user_api="blas")


def one_blas_thread(fn: Callable[P, R]) -> Callable[P, R]:
    """Run ``fn`` with one BLAS thread, the caller's limit restored afterwards."""

    @wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper
