"""Monte Carlo campaigns on Dask: every scenario x controller x gain set x seed.

- :mod:`.spec`: the grid (seed ranges, scenario overrides validated against the scenario schema)
- :mod:`.runner`: one run on a worker (in-process loop or the ROS graph), its metrics and status
- :mod:`.results`: ``DIR/runs.csv`` and ``DIR/runs/<run>/``, written as each run finishes
- :mod:`.engine`: the Dask client (LocalCluster or ``--scheduler``), submission, retries, resume
- :mod:`.summary`, :mod:`.figures`: per-group statistics with bootstrap intervals, box plots
"""
