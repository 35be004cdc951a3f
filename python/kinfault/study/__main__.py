"""``python -m kinfault.study run SPEC --out DIR [--address ADDR] [--quick]`` and
``python -m kinfault.study report DIR``: exit 0 when done, 1 when some designs failed, 2 on a
bad spec or folder (a one-line message, no traceback), 130 on Ctrl-C."""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional

from .. import KinfaultError
from . import _driver, _report, _spec


def main(argv: Optional[List[str]] = None) -> int:
    """The command line; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m kinfault.study", description="Design studies on Ray (docs/STUDIES.md).")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="evaluate every design of SPEC not yet in DIR")
    run.add_argument("spec", help="the design spec (TOML)")
    run.add_argument("--out", required=True, help="the output folder (resumed if it holds this study)")
    run.add_argument("--address", help="a Ray cluster to join: auto, HOST:PORT or ray://HOST:PORT (default: a local Ray on this machine's cores)")
    run.add_argument("--quick", action="store_true", help="small N and coarse steps (paper --quick), for tests and first looks")
    rep = commands.add_parser("report", help="write DIR/report.html")
    rep.add_argument("out", help="the study's output folder")
    args = parser.parse_args(argv)
    try:
        if args.command == "run":
            spec = _spec.load(args.spec)
            failed = _driver.run(spec, args.out, address=args.address, quick=args.quick)
            if failed:
                print(f"study: {failed} designs failed; run again to retry them", file=sys.stderr)
            return 1 if failed else 0
        print(_report.report(args.out))
        return 0
    except KinfaultError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"error: design studies need ray, pyarrow and scipy (pip install \"kinfault[study]\"): {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"error: {e.filename or args.out}: {e.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("study: interrupted; the finished designs are kept, run again to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
