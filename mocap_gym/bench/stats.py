"""Non-parametric statistics over benchmark results: one import for all of them.

The analysis follows the paper's section 5.4 and the protocol it cites (Demšar 2006;
García et al. 2009): a Friedman test with the Iman–Davenport correction over a table of
problems × algorithms, Holm's step-down post-hoc against a control (the best average rank),
and Wilcoxon signed-rank tests for the pairs the paper asks about (each evolutionary
algorithm against its particle-filter counterpart, hierarchical against holistic, 39 against
28 DOF). It lives in four modules, re-exported here:

* :mod:`mocap_gym.bench.schema`: the results table's columns, dtypes and validation;
* :mod:`mocap_gym.bench.aggregate`: per-run and per-cell summaries, the problem table, and
  the units of analysis (run, problem, treatment);
* :mod:`mocap_gym.bench.nonparametric`: the generic tests (Friedman, Iman–Davenport, Holm,
  Wilcoxon signed-rank);
* :mod:`mocap_gym.bench.findings`: the paper's findings (i)–(iii) and their pairs.
"""

from __future__ import annotations

from mocap_gym.bench.aggregate import (
    order_algorithms,
    problem_table,
    run_summary,
    summary_table,
    treatment_labels,
)
from mocap_gym.bench.findings import (
    FINDINGS,
    HIERARCHICAL_COUNTERPART,
    PF_COUNTERPART,
    Pair,
    evaluate_findings,
    findings_by_protocol,
    paper_pairs,
    wilcoxon_pairs,
)
from mocap_gym.bench.nonparametric import (
    FriedmanResult,
    HolmResult,
    SignedRankResult,
    friedman_iman_davenport,
    holm_adjust,
    holm_vs_control,
    wilcoxon_signed_rank,
)
from mocap_gym.bench.schema import (
    DEFAULT_PROTOCOL,
    PROBLEM_KEYS,
    PROTOCOL,
    REQUIRED_COLUMNS,
    RUN_KEYS,
    by_protocol,
    failed_runs,
    ok_frames,
    protocols,
    results_problems,
    validate_results,
)

__all__ = [
    "DEFAULT_PROTOCOL",
    "FINDINGS",
    "HIERARCHICAL_COUNTERPART",
    "PF_COUNTERPART",
    "PROBLEM_KEYS",
    "PROTOCOL",
    "REQUIRED_COLUMNS",
    "RUN_KEYS",
    "FriedmanResult",
    "HolmResult",
    "Pair",
    "SignedRankResult",
    "by_protocol",
    "evaluate_findings",
    "failed_runs",
    "findings_by_protocol",
    "friedman_iman_davenport",
    "holm_adjust",
    "holm_vs_control",
    "ok_frames",
    "order_algorithms",
    "paper_pairs",
    "problem_table",
    "protocols",
    "results_problems",
    "run_summary",
    "summary_table",
    "treatment_labels",
    "validate_results",
    "wilcoxon_pairs",
    "wilcoxon_signed_rank",
]
