"""One BLAS thread for flexbeam's processes, set by each entry point before numpy loads.

flexbeam's matrices are at most ~70 × 70, where threaded BLAS only adds synchronisation
(docs/architecture.md). The runtimes read their thread count when numpy first loads, so the
entry points (``flexbeam``, the node executables through :func:`run_node`, the test session)
call :func:`use_one_blas_thread` first; importing a flexbeam module changes no setting.
"""

import importlib
import os

#: The variables the BLAS and OpenMP runtimes numpy and scipy ship with read.
BLAS_THREAD_VARIABLES = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


def use_one_blas_thread() -> None:
    """Default every variable of :data:`BLAS_THREAD_VARIABLES` to 1; a user's own setting wins."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, '1')


def run_node(module: str, args: list[str] | None) -> int:
    """Set one BLAS thread, then import the node ``module`` (numpy with it) and run its main."""
    use_one_blas_thread()
    return int(importlib.import_module(module).main(args))
