"""Reproduce the MPTD3 paper's experiments (Sec. 5) and write docs/RESULTS.md.

    python tools/reproduce.py --help               # the parts (train, evaluate, diagnose, export, report, all, status, verify)

Run it inside the checkout (its root or a folder in it); the logic is ``tools/research/reproduce.py``.
"""
import sys

from research.layout import NotACheckout, find_checkout  # tools/research, beside this script

try:
    sys.path.insert(0, str(find_checkout()))  # the checkout's uavsim and agents, installed or not
except NotACheckout as exc:
    sys.exit(f"reproduce.py: error: {exc}")

from research.reproduce import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
