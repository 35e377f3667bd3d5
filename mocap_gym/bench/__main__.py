"""``python -m mocap_gym.bench [perf|run|report|list|cost] ...``: one parser, one function per subcommand.

* ``perf``: fitness evaluations per second per backend (:mod:`mocap_gym.bench.perf`);
* ``cost``: a grid's projected wall time from measured per-frame cost (:mod:`mocap_gym.bench.cost`);
* ``run``, ``report``, ``list`` and the default job (no subcommand): benchmark grids of the
  optimizer zoo (:mod:`mocap_gym.bench.cli`).

Each module exposes ``register_<name>(subparsers)``, which adds its subparser with
``func=cmd_<name>`` (namespace -> exit status); add a subcommand by registering it in
:func:`build_parser`.
"""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    from mocap_gym.bench import cli
    from mocap_gym.bench.cost import register_cost
    from mocap_gym.bench.perf import register_perf

    parser = argparse.ArgumentParser(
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
    args = build_parser().parse_args(argv)
    if args.command is None:
        from mocap_gym.bench.cli import default_job

        return int(default_job())
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
