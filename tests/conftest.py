"""Shared test fixtures."""
import pytest


@pytest.fixture
def one_torch_thread():
    """Tiny networks: threads only add overhead (and the test box is shared)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
