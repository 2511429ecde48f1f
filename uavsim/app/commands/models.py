"""``uavsim models``: the shipped agents, one line each from their cards."""
from __future__ import annotations

from uavsim.app.zoo.catalog import format_listing, list_models, model_dirs




def register(groups) -> None:
    p = groups.add_parser("models", help="list the shipped agents (usable by name as CHECKPOINT)",
                          description="List the trained agents found (UAVSIM_MODEL_PATH, then models/), "
                                      "one line from each model card: training map and settings, test "
                                      "capture and tracking rates. A name works wherever a CHECKPOINT is asked for.")
    p.set_defaults(func=cmd_models)


def cmd_models(args) -> int:
    import sys

    infos = list_models()
    if not infos:
        print("uavsim models: no models found (looked in: " + ", ".join(map(str, model_dirs())) + ")",
              file=sys.stderr)
        return 1
    print(format_listing(infos))
    return 0
