"""``uavsim plot``: training curves of runs (``uavsim.app.plots.curves``)."""
from __future__ import annotations

import argparse
from pathlib import Path

from uavsim.app.commands import fail


def register(groups) -> None:
    p = groups.add_parser(
        "plot",
        help="training curves of one or more runs (reward, steps, success rate)",
        description="Plot cumulative reward, steps per episode and success rate against episode "
        "from each RUN_DIR/metrics.csv, runs overlaid (like the paper's Figs. 6 and 7).",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", type=Path)
    p.add_argument("--out", type=Path, default=Path("curves.png"), help="output PNG (default curves.png)")
    p.add_argument("--window", type=int, default=50, help="moving-average window in episodes (default 50)")
    p.set_defaults(func=cmd_plot)


# ---------------------------------------------------------------------------- plot
def cmd_plot(args: argparse.Namespace) -> int:
    from uavsim.app.plots.curves import plot_curves

    try:
        out = plot_curves(args.run_dirs, args.out, window=args.window)
    except ValueError as exc:
        return fail("plot", str(exc))
    print(f"training curves of {len(args.run_dirs)} run(s) -> {out}")
    return 0


