"""The ``obdsmc`` command line."""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="obdsmc", description="Observer-based discrete sliding mode control.")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="recompute the thesis's designs and write tables to a folder")
    rep.add_argument("--out", default="obdsmc-results", help="output folder (default: ./obdsmc-results)")
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        from obdsmc.reproduce import reproduce

        reproduce(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
