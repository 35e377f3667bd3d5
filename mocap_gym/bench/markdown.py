"""Markdown cells and tables for the bench report (GitHub-flavoured, no dependency)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

__all__ = ["fmt_cell", "fmt_p", "markdown_table"]


def fmt_cell(x: object) -> str:
    """Format a cell: floats to 4 significant digits (p-values keep their exponent)."""
    if isinstance(x, bool | np.bool_):
        return "yes" if x else "no"
    if isinstance(x, float | np.floating):
        if math.isnan(x):
            return "–"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        return f"{x:.4g}"
    return str(x).replace("|", "\\|").replace("\n", " ")


def markdown_table(df: pd.DataFrame, index: bool = False) -> str:
    """Render ``df`` as a GitHub-flavoured Markdown table (no dependency on tabulate)."""
    if index:
        df = df.reset_index()
    if df.empty:
        return "_(empty)_\n"
    head = "| " + " | ".join(str(c) for c in df.columns) + " |"
    sep = "|" + "|".join("---" for _ in df.columns) + "|"
    body = [
        "| " + " | ".join(fmt_cell(v) for v in row) + " |" for row in df.itertuples(index=False)
    ]
    return "\n".join([head, sep, *body]) + "\n"


def fmt_p(x: float) -> str:
    """A p-value to 3 significant digits ("–" for None or NaN)."""
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"
