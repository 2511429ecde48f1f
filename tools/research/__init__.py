"""Research and report scripts: the paper's reproduction, docs/RESULTS.md, the study report and the
reward diagnosis. They run from a checkout (``python tools/reproduce.py``, ``python
tools/diagnose_reward.py``) and import the library; nothing in ``uavsim`` or ``agents`` imports them."""
