"""Root pytest configuration: the opt-in ``slow`` marker (``pytest --runslow``)."""

# Before anything imports numpy: one BLAS thread (see flexbeam_msgs_py/__init__.py).
import pytest

import flexbeam_msgs_py  # noqa: F401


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
