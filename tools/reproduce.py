"""Reproduce the MPTD3 paper's experiments (Sec. 5) and write docs/RESULTS.md.

    python tools/reproduce.py --help               # the parts (train, evaluate, diagnose, export, report, all, status, verify)

The logic is ``tools/research/reproduce.py``; this script only runs it from a checkout.
"""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the checkout's uavsim and agents, installed or not
sys.path.insert(0, str(HERE))  # tools/: the research package

from research.reproduce import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
