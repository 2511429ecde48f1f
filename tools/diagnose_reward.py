"""Why an agent times out or leaves the arena: replay its failed test episodes and branch them.

    python tools/diagnose_reward.py CHECKPOINT [--scenario simple] [--episodes 1000] [--exits] [--out FILE.json]

The method and the logic are ``tools/research/diagnose.py``; this script only runs it from a checkout.
"""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the checkout's uavsim and agents, installed or not
sys.path.insert(0, str(HERE))  # tools/: the research package

from research.diagnose import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
