"""One BLAS thread for flexbeam's processes, set by each entry point before numpy loads.

flexbeam's matrices are at most ~70 × 70 (3 + N with N ≤ 16 modes, doubled for the state):
threaded BLAS only adds synchronisation there: on a loaded 2-core machine two threads made
scipy's expm of a 4 × 4 matrix ≈ 9× slower (87 µs against 9.9 µs CPU, docs/architecture.md).
OpenBLAS, OpenMP and MKL read their thread count once, when the library loads, i.e. when numpy
(or scipy's own BLAS) is first imported: so the entry points (the ``flexbeam`` command, the
node executables, the test session) call :func:`use_one_blas_thread` before they import
anything that imports numpy (the node executables through :func:`run_node`), and importing a
flexbeam module changes no setting. This module imports nothing that loads numpy.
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
