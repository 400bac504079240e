"""One BLAS thread for the model's small dense linear algebra."""

from __future__ import annotations

import functools

from threadpoolctl import ThreadpoolController


@functools.cache
def _controller() -> ThreadpoolController:
    """The process's BLAS libraries, found once (scanning them costs ~1.5 ms)."""
    return ThreadpoolController()


def single_threaded_blas(func):
    """Run ``func`` with BLAS limited to one thread.

    The model's matrices are 4x4 and 7x7, where BLAS threads only add overhead; on a loaded
    2-core machine OpenBLAS's spinning worker threads made a 7x7 ``scipy.linalg.expm``
    about 100 times slower (4.6 ms instead of 0.04 ms). The limit is lifted on return.
    """

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with _controller().limit(limits=1, user_api="blas"):
            return func(*args, **kwargs)

    return wrapper
