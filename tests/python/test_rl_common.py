"""Shared fixtures of the policy / RL tests (imported by test_policy.py and test_rl_*.py; holds no tests)."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Tiny networks run far faster on one intra-op thread (measured ~10x on the shared 2-core machine)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
