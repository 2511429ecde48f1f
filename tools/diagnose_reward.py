"""Why an agent times out or leaves the arena: replay its failed test episodes and branch them.

    python tools/diagnose_reward.py CHECKPOINT [--scenario simple] [--episodes 1000] [--exits] [--out FILE.json]

The method and the logic are ``tools/research/diagnose.py``.
"""
import sys

from research.layout import NotACheckout, find_checkout  # tools/research, beside this script

try:
    sys.path.insert(0, str(find_checkout()))  # run inside a checkout: its uavsim and agents, installed or not
except NotACheckout:
    pass  # elsewhere: the installed uavsim

from research.diagnose import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
