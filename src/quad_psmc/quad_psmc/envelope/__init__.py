"""Robustness envelopes on the campaign engine: where each controller fails, with confidence.

- :mod:`.axes`: the axes, each one scalar of a scenario file, and how a probe sets it
- :mod:`.failure`: what failing means, defined once
- :mod:`.search`: bisection along one axis and direction
- :mod:`.stats`: Wilson intervals, one-factor boundaries and their 95 % intervals, comparisons
- :mod:`.sobol`: Saltelli sample and Sobol indices (checked on the Ishigami function)
- :mod:`.design`: the configuration (``DIR/envelope.json``), the probes, who flies which
- :mod:`.runner`: rounds of campaigns in one folder on one Dask cluster; size and time estimate
- :mod:`.table`: ``DIR/envelope.csv``, one row per run
- :mod:`.summary`, :mod:`.report`, :mod:`.figures`: boundaries, verdicts, slices, indices, the
  report section "Where each controller fails" and its figures, from the CSV
"""
