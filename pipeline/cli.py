"""`pipeline STAGE INPUT -o OUTPUT [options]`: a thin command line over the Python API."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from mocap.errors import SkulkError
from pipeline.progress import set_quiet
from pipeline.signals import term_as_interrupt

# Subcommand name -> module under pipeline.commands, in pipeline order.
COMMANDS = {
    "synth": "synth",
    "ingest": "ingest",
    "distances": "distances",
    "build-graph": "build_graph",
    "annotate": "annotate",
    "walk": "walk",
    "scene": "scene",
    "train": "train",
    "evaluate": "evaluate",
    "table1": "table1",
    "benchmark": "benchmark",
    "demo": "demo",
    "play": "play",
}


def _modules():
    for name, module in COMMANDS.items():
        yield name, importlib.import_module(f"pipeline.commands.{module}")


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors are one line (and exit 2, as argparse does)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pipeline",
        description="skulk: motion graphs from BVH clips and a learned controller "
        "for a hostile world.",
    )
    sub = parser.add_subparsers(dest="command", metavar="STAGE", required=True)
    for name, mod in _modules():
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=mod.HELP,
            epilog=f"example:\n  {mod.EXAMPLE}"
            + (f"\n\n{mod.NOTES}" if hasattr(mod, "NOTES") else ""),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.add_argument(
            "-q", "--quiet", action="store_true",
            help="no progress bars (they show only when stderr is a terminal)",
        )  # fmt: skip
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point: exit 0 on success, 1 when the work fails, 2 for bad input or usage."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, printed): a code, as for run errors
        return int(exc.code or 0)
    set_quiet(args.quiet)
    try:
        with term_as_interrupt():  # a `kill` cleans up as Ctrl-C does: no temporary file left
            return int(args._run(args) or 0)
    except SkulkError as exc:
        print(f"pipeline {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the checks up front could not foresee (e.g. a full disk)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"pipeline {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"pipeline {args.command}: error: out of memory", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # The process ends here: nothing a library logs on its way out (Dask's shutdown, say)
        # may follow the one line that says what happened.
        logging.disable(logging.CRITICAL)
        print(f"pipeline {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
