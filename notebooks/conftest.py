"""The notebooks run in the full tier only (marked ``verify``): each is a fresh kernel that
compiles its own programs. The quick tier (``pytest -m "not verify"``) leaves them out."""

import pytest


def pytest_itemcollected(item):
    item.add_marker(pytest.mark.verify)
