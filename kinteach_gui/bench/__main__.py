"""``python -m kinteach_gui.bench [GROUP...] [--repeat N]``: run benchmark groups, print JSON lines."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator

from kinteach_gui.bench import motion, multidemo, refine, sim, startup, storage, ui_latency, ur, validate
from kinteach_gui.bench.results import BenchResult

#: group name → runner(repeat, quick) yielding results; every group runs when none is named.
GROUPS: dict[str, Callable[[int, bool], Iterator[BenchResult]]] = {
    "startup": startup.run,
    "validate": validate.run,
    "storage": storage.run,
    "motion": motion.run,
    "refine": refine.run,
    "multidemo": multidemo.run,
    "sim": sim.run,
    "ui_latency": ui_latency.run,
    "ur": ur.run,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m kinteach_gui.bench", description=__doc__)
    parser.add_argument("groups", nargs="*", metavar="GROUP", help=f"groups to run (default: all of {', '.join(GROUPS)})")
    parser.add_argument("--repeat", type=int, default=5, help="runs per measurement")
    parser.add_argument("--quick", action="store_true", help="smaller inputs, to check that the benchmarks run")
    args = parser.parse_args(argv)
    unknown = [g for g in args.groups if g not in GROUPS]
    if unknown:
        parser.error(f"unknown group {unknown[0]!r}; valid groups: {', '.join(GROUPS)}")
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    for group in args.groups or list(GROUPS):
        for result in GROUPS[group](args.repeat, args.quick):
            print(result.to_json(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
