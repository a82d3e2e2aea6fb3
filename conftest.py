"""Root pytest configuration: one BLAS thread, and the opt-in ``slow`` marker (``--runslow``)."""

import pytest

from flexbeam_msgs_py.blas_threads import use_one_blas_thread

# Before any test module imports numpy (pytest and its plugins do not).
use_one_blas_thread()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption('--runslow', action='store_true', default=False,
                     help='also run tests marked slow (long studies)')


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption('--runslow'):
        return
    skip_slow = pytest.mark.skip(reason='slow study: run with --runslow')
    for item in items:
        if 'slow' in item.keywords:
            item.add_marker(skip_slow)
