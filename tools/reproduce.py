"""Reproduce the MPTD3 paper's experiments (Sec. 5) and write docs/RESULTS.md.

    python tools/reproduce.py --help               # the parts (train, evaluate, diagnose, export, report, all, status, verify)

The logic is ``uavsim.app.reproduce``; this script only runs it from a checkout.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # a checkout without an install

from uavsim.app.reproduce import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
