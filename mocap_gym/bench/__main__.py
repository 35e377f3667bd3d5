"""``python -m mocap_gym.bench [perf|run|report|list|cost] ...``: one parser, one function per subcommand.

* ``perf``: fitness evaluations per second per backend (:mod:`mocap_gym.bench.perf`);
* ``cost``: a grid's projected wall time from measured per-frame cost (:mod:`mocap_gym.bench.cost`);
* ``run``, ``report``, ``list`` and the default job (no subcommand): benchmark grids of the
  optimizer zoo (:mod:`mocap_gym.bench.cli`).

Errors of the command line (an unknown option, a value out of range) and bad input are one
line on stderr and exit status 2, never a traceback.

Each module exposes ``register_<name>(subparsers)``, which adds its subparser with
``func=cmd_<name>`` (namespace -> exit status); add a subcommand by registering it in
:func:`build_parser`.
"""

from __future__ import annotations

import argparse
import sys


class BenchParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2 (the
    subcommands' parsers are of this class too)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from mocap_gym.bench import cli
    from mocap_gym.bench.cost import register_cost
    from mocap_gym.bench.perf import register_perf

    parser = BenchParser(
        prog="python -m mocap_gym.bench",
        description="mocap_gym benchmarks. Without a subcommand: the quick preset of the "
        "optimizer comparison into ./mocap_gym_results, then its report.",
    )
    sub = parser.add_subparsers(dest="command")
    register_perf(sub)
    cli.register_run(sub)
    cli.register_report(sub)
    cli.register_list(sub)
    register_cost(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the subcommand; its exit status. Bad input (a ``ValueError`` or
    an ``OSError`` such as a folder that cannot be written) is one line on stderr and 2."""
    from mocap_gym.bench.cli import default_job, one_line

    args = build_parser().parse_args(argv)
    try:
        if args.command is None:
            return int(default_job())
        return int(args.func(args))
    except (ValueError, OSError) as e:
        print(f"error: {one_line(str(e))}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
