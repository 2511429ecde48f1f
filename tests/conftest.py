"""Shared test fixtures."""
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

# tools/: the research scripts (``import research``) run from the checkout and are not installed
sys.path.append(str(Path(__file__).resolve().parent.parent / "tools"))

HEADLESS = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
"""The environment without any display: a subprocess started with it has no window unless given one."""


@pytest.fixture
def one_torch_thread():
    """Tiny networks: threads only add overhead (and the test box is shared)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def xvfb():
    """A virtual X display for a module's window tests: its environment for a subprocess."""
    if not shutil.which("Xvfb"):
        pytest.skip("Xvfb is not installed (apt-get install -y xvfb): the window tests need a display")
    for n in range(91, 120):
        if not os.path.exists(f"/tmp/.X{n}-lock") and not os.path.exists(f"/tmp/.X11-unix/X{n}"):
            break
    else:
        pytest.skip("no free X display number for Xvfb")
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while not os.path.exists(f"/tmp/.X11-unix/X{n}"):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.skip(f"Xvfb :{n} did not start")
        time.sleep(0.05)
    yield dict(HEADLESS, DISPLAY=f":{n}", SDL_AUDIODRIVER="dummy")
    proc.terminate()
    proc.wait(timeout=10)
