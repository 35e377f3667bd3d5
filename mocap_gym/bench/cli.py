"""The ``run``, ``report`` and ``list`` subcommands of ``python -m mocap_gym.bench``.

Usage::

    python -m mocap_gym.bench                                # the default job, see below
    python -m mocap_gym.bench run --preset quick --out DIR   # a shipped preset
    python -m mocap_gym.bench run --config grid.toml --out DIR [--executor process|serial|dask]
                                  [--workers N] [--scheduler tcp://HOST:PORT] [--retry-failed]
    python -m mocap_gym.bench run --resume --out DIR         # continue the grid stored in DIR
    python -m mocap_gym.bench report DIR                     # DIR/report/report.md + figures
    python -m mocap_gym.bench list [presets|optimizers|sequences]

**Default job** (no subcommand): the ``quick`` comparison of the zoo on the built-in suite into
``./mocap_gym_results`` (resumed if it is there), then its report, i.e. ``run --preset quick
--out ./mocap_gym_results`` followed by ``report ./mocap_gym_results``.

Resume is the default: running into a folder that holds results of the same grid context skips
the finished runs (see :mod:`mocap_gym.bench.runner`); ``--resume`` additionally requires the
folder to exist, and without ``--preset``/``--config`` continues the grid stored there.

Exit status of ``run``: 0 when every run of the grid is finished and ok, 3 when some runs
failed (they are recorded with their tracebacks; ``--retry-failed`` runs them again), 2 for
bad input (an invalid grid or results folder; nothing was run).

Each ``register_*`` function adds one subparser with its ``func`` (called with the parsed
namespace, returning the exit status); :mod:`mocap_gym.bench.__main__` registers them.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path
from typing import Any

__all__ = [
    "DEFAULT_OUT",
    "default_job",
    "register_list",
    "register_report",
    "register_run",
]

DEFAULT_OUT = Path("mocap_gym_results")
log = logging.getLogger("mocap_gym.bench")


class _TqdmHandler(logging.Handler):
    """Console logging that does not break tqdm's bars; per-run lines stay in the log file."""

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(record, "per_run", False) and record.levelno < logging.WARNING:
            return
        try:
            from tqdm.auto import tqdm

            msg = self.format(record)
            if record.levelno >= logging.ERROR and "\n" in msg:
                msg = msg.splitlines()[0] + " ... " + msg.strip().splitlines()[-1]
            tqdm.write(msg, file=sys.stderr)
        except Exception:
            self.handleError(record)


def _console_logging() -> None:
    if not any(isinstance(h, _TqdmHandler) for h in log.handlers):
        h = _TqdmHandler(logging.INFO)
        h.setFormatter(logging.Formatter("%(message)s"))
        log.addHandler(h)
    log.setLevel(logging.INFO)


def one_line(msg: str) -> str:
    """``msg`` on one line: its lines joined by "; " (a grid's list of problems, ...)."""
    parts = [ln.strip().removeprefix("- ").strip() for ln in str(msg).splitlines()]
    return "; ".join(p for p in parts if p).replace(":;", ":")


def _error(msg: str) -> int:
    print(f"error: {one_line(msg)}", file=sys.stderr)
    return 2


def positive_int(text: str) -> int:
    """argparse type: an int >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an int >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an int >= 1, got {value}")
    return value


def significance(text: str) -> float:
    """argparse type: a significance level, a float in (0, 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {text!r}") from None
    if not 0.0 < value < 1.0:  # NaN fails too
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {text}")
    return value


def subcommand(subparsers: Any, name: str, help: str, description: str) -> argparse.ArgumentParser:
    """A sub-command parser whose ``--help`` shows each option's default."""
    return subparsers.add_parser(
        name,
        help=help,
        description=description,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )


# --------------------------------------------------------------------------------------------
# run
# --------------------------------------------------------------------------------------------
def register_run(subparsers: Any) -> argparse.ArgumentParser:
    from mocap_gym.bench.executors import EXECUTORS

    p = subcommand(
        subparsers,
        "run",
        help="run a grid (a preset or a TOML/YAML file) into a results folder",
        description=(
            "Run every run of a grid not yet in --out. Results go to OUT/runs/<run_id>.parquet "
            "(atomically, run by run), the log to OUT/bench.log. Resume is the default: finished "
            "runs are skipped, so re-running an interrupted command continues it and re-running "
            "a finished grid does nothing."
        ),
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--preset", help="a shipped grid (see `list presets`): paper, quick, smoke")
    src.add_argument("--config", type=Path, help="a grid file (.toml, .yaml)")
    p.add_argument("--out", type=Path, required=True, help="results folder")
    p.add_argument(
        "--protocol",
        action="append",
        default=None,
        help="run under this tracking protocol (a name of `list protocols` or a TOML file) instead "
        "of the grid's; repeat it for several",
    )
    p.add_argument(
        "--anytime",
        action="store_true",
        help="keep every evaluation's best-so-far fitness and error: IOHprofiler logs in "
        "OUT/anytime (for IOHanalyzer) and the report's fixed-budget / ECDF figures",
    )
    p.add_argument("--executor", choices=EXECUTORS, default="process", help="where runs execute")
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="processes / dask workers (default: all cores)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of a dask scheduler, tcp://HOST:PORT (implies --executor dask)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="require OUT to hold a grid already; without --preset/--config, continue the grid stored in OUT",
    )
    p.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate, print the grid's size and what is left, run nothing",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--report", action="store_true", help="write the report when the grid is done")
    p.set_defaults(func=cmd_run)
    return p


def _load_grid(args: argparse.Namespace):
    from mocap_gym.bench.grid import Grid
    from mocap_gym.bench.runner import grid_from_dir

    protocols = getattr(args, "protocol", None)
    if args.preset:
        grid = Grid.preset(args.preset)
    elif args.config:
        grid = Grid.load(args.config)
    elif args.resume:
        if protocols:
            raise ValueError("--protocol changes the grid; it does not go with --resume alone")
        return grid_from_dir(args.out)
    else:
        raise ValueError(
            "say which grid to run: --preset NAME, --config FILE, or --resume --out DIR"
        )
    if protocols:
        grid = grid.replace(protocols=protocols)
    return grid.replace(anytime=True) if getattr(args, "anytime", False) else grid


def cmd_run(args: argparse.Namespace) -> int:
    from mocap_gym.bench.results_folder import check_results_dir, finished_runs
    from mocap_gym.bench.run_spec import GridError
    from mocap_gym.bench.runner import run_grid

    _console_logging()
    try:
        grid = _load_grid(args)
        if args.resume:
            check_results_dir(args.out, None, resume=True)
        if args.dry_run:
            grid.validate()
            check_results_dir(args.out, grid)
            runs = grid.runs()
            done = finished_runs(args.out) if args.out.is_dir() else {}
            left = [
                r
                for r in runs
                if r.run_id not in done or (args.retry_failed and done[r.run_id] == "failed")
            ]
            size = grid.size()
            print(
                f"grid {grid.name!r}: "
                + " x ".join(f"{v} {k}" for k, v in size.items() if k != "runs")
            )
            print(
                f"{len(runs)} runs; {len(runs) - len(left)} already in {args.out}; {len(left)} to run"
            )
            return 0
        summary = run_grid(
            grid,
            args.out,
            executor=args.executor,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            retry_failed=args.retry_failed,
            progress=not args.no_progress,
        )
    except GridError as e:
        return _error(str(e))
    except ValueError as e:
        return _error(str(e))
    print(summary.message())
    status = 3 if _n_failed(args.out) else 0
    if status:
        print(
            f"{_n_failed(args.out)} run(s) of {args.out} failed; tracebacks in "
            f"{args.out / 'bench.log'} (and the report); --retry-failed runs them again",
            file=sys.stderr,
        )
    if args.report:
        cmd_report(
            argparse.Namespace(
                dir=args.out,
                report_dir=None,
                alpha=0.05,
                title=None,
                no_references=False,
                workers=getattr(args, "workers", None),
            )
        )
    return status


def _n_failed(out: Path) -> int:
    from mocap_gym.bench.results_folder import finished_runs

    return sum(s == "failed" for s in finished_runs(out).values())


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------
def register_report(subparsers: Any) -> argparse.ArgumentParser:
    p = subcommand(
        subparsers,
        "report",
        help="write the statistics and figures of a results folder",
        description=(
            "Load DIR's results and write DIR/report/report.md (Markdown), figures/*.png and "
            "tables/*.csv: mean and median errors, Friedman with Iman-Davenport, Holm post-hoc, "
            "Wilcoxon signed-rank tests for the paper's pairs, box plots, error along the "
            "sequence, error against budget and wall time. Prints the key tables."
        ),
    )
    p.add_argument("dir", type=Path, help="results folder written by `run`")
    p.add_argument(
        "--report-dir", type=Path, default=None, help="where to write (default DIR/report)"
    )
    p.add_argument("--alpha", type=significance, default=0.05, help="significance level, in (0, 1)")
    p.add_argument("--title", default=None, help="title of the report")
    p.add_argument(
        "--no-references",
        action="store_true",
        help="leave out the reference floors (the error of not tracking and the fitness of the "
        "true pose) and the mask quality, which load the grid's sequences",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="processes computing the reference floors (default: all cores)",
    )
    p.set_defaults(func=cmd_report)
    return p


_PRINTED_SECTIONS = (
    "## Data",
    "## Findings",
    "## Does each sequence show tracking?",
    "## Reference floors",
    "## Friedman",
    "## Wilcoxon",
    "## Failed runs",
)


def _key_sections(md: str, max_lines: int = 40) -> str:
    """The report's sections worth printing (long tables truncated)."""
    out, keep, n = [], False, 0
    for line in md.splitlines():
        if line.startswith("## "):
            keep, n = line.startswith(_PRINTED_SECTIONS), 0
        if keep:
            n += 1
            if n <= max_lines:
                out.append(line)
            elif n == max_lines + 1:
                out.append("... (see the report for the rest)")
    return "\n".join(out)


def _references(df, meta: dict, workers: int = 1):
    """``(reference floors, mask quality)`` of the results' sequences (each None, with a
    warning on stderr, when it cannot be computed here, e.g. the grid's sequences are gone);
    the floors computed on ``workers`` processes."""
    from mocap_gym.bench.grid import Grid
    from mocap_gym.bench.reference import mask_quality_table, reference_table

    try:
        grid = Grid.from_dict(meta["grid"])
        present = set(zip(df["sequence"], df["layout"].astype(str), strict=True))
        specs = [s for s in grid.runs() if (s.sequence, s.layout) in present]
    except Exception as e:  # the report stands without them
        print(f"warning: reference floors and mask quality left out: {e}", file=sys.stderr)
        return None, None
    refs = _or_warn(
        "reference floors",
        lambda: reference_table(specs, progress=True, workers=workers),
    )
    return refs, _or_warn("mask quality", lambda: mask_quality_table(specs))


def _or_warn(what: str, compute):
    """``compute()``, or None with a warning on stderr if it fails (the report stands without)."""
    try:
        return compute()
    except Exception as e:
        print(f"warning: {what} left out: {e}", file=sys.stderr)
        return None


#: Sub-folder of a results folder holding the runs' anytime logs (IOHprofiler format).
ANYTIME_DIR = "anytime"


def _anytime_logs(out: Path):
    """The anytime logs of ``out/anytime`` (:func:`mocap_gym.bench.anytime.read_ioh`), or None
    when there are none or they cannot be read (with a warning on stderr)."""
    from mocap_gym.bench.anytime import read_ioh

    folder = out / ANYTIME_DIR
    if not folder.is_dir():
        return None
    try:
        return read_ioh(folder)
    except ValueError as e:
        print(f"warning: anytime figures left out: {one_line(str(e))}", file=sys.stderr)
        return None


def cmd_report(args: argparse.Namespace) -> int:
    import pandas as pd

    from mocap_gym.bench.aggregate import order_algorithms, run_summary
    from mocap_gym.bench.report import markdown_table, write_report
    from mocap_gym.bench.results_folder import GRID_JSON, read_grid_json, scan_results

    try:
        if read_grid_json(args.dir) is None:
            raise ValueError(f"{str(args.dir)!r} holds no {GRID_JSON}: not a results folder")
        stored = scan_results(args.dir)
    except ValueError as e:
        return _error(str(e))
    for line in stored.problems:
        print(f"warning: {line}", file=sys.stderr)
    df = stored.table
    if df.empty:
        left_out = f" ({len(stored.problems)} file(s) left out)" if stored.problems else ""
        return _error(f"{args.dir} holds no finished runs yet{left_out}")
    meta = read_grid_json(args.dir) or {}
    grid = meta.get("grid")
    name = grid.get("name", "") if isinstance(grid, dict) else ""
    title = args.title or (f"mocap_gym benchmark: grid {name!r}" if name else "mocap_gym benchmark")
    workers = args.workers or os.cpu_count() or 1
    refs, quality = (None, None) if args.no_references else _references(df, meta, workers)
    anytime = _anytime_logs(Path(args.dir))
    try:
        path = write_report(
            df,
            args.report_dir or Path(args.dir) / "report",
            title=title,
            alpha=args.alpha,
            references=refs,
            left_out=stored.problems,
            anytime=anytime,
            mask_quality=quality,
        )
    except (ValueError, OSError) as e:
        return _error(str(e))
    runs = run_summary(df)
    if not runs.empty:
        pivot = (
            runs.groupby(["treatment", "layout", "budget"])["error_mm"]
            .agg(["mean", "median", "count"])
            .reset_index()
            .rename(
                columns={
                    "mean": "mean_run_error_mm",
                    "median": "median_run_error_mm",
                    "count": "runs",
                }
            )
        )
        pivot["order"] = pivot["treatment"].map(
            {t: i for i, t in enumerate(order_algorithms(pivot["treatment"]))}
        )
        pivot = pivot.sort_values(["layout", "budget", "order"]).drop(columns="order")
        print("## Mean run error per algorithm × layout × budget (over sequences and seeds)\n")
        print(markdown_table(pd.DataFrame(pivot)))
        print()
    print(_key_sections(path.read_text(encoding="utf-8")))
    print(f"\nreport: {path}")
    return 0


# --------------------------------------------------------------------------------------------
# list
# --------------------------------------------------------------------------------------------
def register_list(subparsers: Any) -> argparse.ArgumentParser:
    p = subcommand(
        subparsers,
        "list",
        help="show presets, optimizers and sequences",
        description="Show the shipped presets (with their sizes), the optimizers of the registry "
        "(with their options) and the sequences of the suites.",
    )
    p.add_argument(
        "what",
        nargs="?",
        choices=("presets", "protocols", "optimizers", "sequences"),
        help="only this part",
    )
    p.set_defaults(func=cmd_list)
    return p


def cmd_list(args: argparse.Namespace) -> int:
    from mocap_gym.bench.grid import Grid
    from mocap_gym.bench.preset_files import preset_names
    from mocap_gym.bench.run_spec import GridError
    from mocap_gym.datasets.resolver import registered_sequences

    what = args.what
    if what in (None, "presets"):
        print("presets (run --preset NAME):")
        for name in preset_names():
            g = Grid.preset(name)
            try:
                n = f"{g.size()['runs']} runs"
            except GridError:
                n = "? runs (its sequences are not available)"
            print(f"  {name:8s} {n:>12s}  {g.description}")
    if what in (None, "protocols"):
        from mocap_gym.problem import DEFAULT_PROTOCOL, PROTOCOLS

        print(f"protocols (run --protocol NAME; the default is {DEFAULT_PROTOCOL}):")
        for name, proto in PROTOCOLS.items():
            print(f"  {name:8s} {proto.description}")
    if what in (None, "optimizers"):
        import optimizers

        print(
            "optimizers (algorithms; prefix h- for the hierarchical variant, ng:<Name> for nevergrad's):"
        )
        for name in optimizers.names():
            opts = optimizers.options_of(name)
            print(
                f"  {name:14s} options: {', '.join(opts) if opts else ('any' if opts is None else 'none')}"
            )
    if what in (None, "sequences"):
        from mocap_gym.datasets.resolver import suite_index

        index = suite_index()
        print("sequences (a suite, suite/sequence, or package.module:function):")
        if not index:
            print("  (no suites: mocap_gym.datasets.suites is not available)")
        for suite, names in index.items():
            print(f"  {suite}: {', '.join(names)}")
        for name in registered_sequences():
            print(f"  {name} (registered)")
    return 0


# --------------------------------------------------------------------------------------------
# default job
# --------------------------------------------------------------------------------------------
def default_job(out: Path = DEFAULT_OUT) -> int:
    """``run --preset quick --out ./mocap_gym_results`` then ``report`` it."""
    print(
        f"mocap_gym.bench: the quick comparison of the zoo on the built-in suite into {out} "
        "(python -m mocap_gym.bench --help for the other commands)",
        file=sys.stderr,
    )
    parser = argparse.ArgumentParser(prog="python -m mocap_gym.bench")
    sub = parser.add_subparsers(dest="command")
    register_run(sub)
    status = cmd_run(parser.parse_args(["run", "--preset", "quick", "--out", str(out)]))
    if status == 2:
        return status
    rep = cmd_report(
        argparse.Namespace(
            dir=out, report_dir=None, alpha=0.05, title=None, no_references=False, workers=None
        )
    )
    return status or rep
