"""The benchmark: the paper's experiment as data, run into results folders and reported.

* grids and runs: :mod:`~mocap_gym.bench.grid` (a :class:`Grid`, presets in ``presets/``),
  :mod:`~mocap_gym.bench.run_spec`, :mod:`~mocap_gym.bench.runner` and
  :mod:`~mocap_gym.bench.executors` (serial, process, dask);
* results: :mod:`~mocap_gym.bench.results_folder`, :mod:`~mocap_gym.bench.schema`,
  :mod:`~mocap_gym.bench.anytime` (IOHprofiler logs);
* statistics and the report: :mod:`~mocap_gym.bench.aggregate`,
  :mod:`~mocap_gym.bench.nonparametric`, :mod:`~mocap_gym.bench.findings`,
  :mod:`~mocap_gym.bench.reference`, :mod:`~mocap_gym.bench.report`;
* the command line ``python -m mocap_gym.bench run | report | list | perf | cost``
  (:mod:`~mocap_gym.bench.cli`, :mod:`~mocap_gym.bench.perf`, :mod:`~mocap_gym.bench.cost`).

``docs/bench.md`` is the manual.
"""
