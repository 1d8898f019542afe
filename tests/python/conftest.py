"""Fixtures shared by several test modules (pytest loads this file for every test under tests/python)."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="module")
def one_thread():
    """Tiny networks run far faster on one intra-op thread (measured ~10x on the shared 2-core machine).
    Modules that train or run small policies use it for all their tests:
    ``pytestmark = pytest.mark.usefixtures("one_thread")``."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
