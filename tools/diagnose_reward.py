"""Why an agent times out or leaves the arena: replay its failed test episodes and branch them.

    python tools/diagnose_reward.py CHECKPOINT [--scenario simple] [--episodes 1000] [--exits] [--out FILE.json]

The method and the logic are ``uavsim.app.diagnose``; this script only runs it from a checkout.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # a checkout without an install

from uavsim.app.diagnose import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
