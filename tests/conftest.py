"""The whole suite runs under the command line's thread limits (:func:`lightest.cli.limit_threads`).

Tests call ``main`` in-process, which sets them for the rest of the session; setting them
before the first test makes every test run as ``lightest`` does, whatever the order.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from lightest.cli import limit_threads

if TYPE_CHECKING:
    import pytest


def pytest_configure(config: pytest.Config) -> None:
    limit_threads()
