"""GPSystemIdentifier's steps: records in, orders chosen, candidates selected, linearised model out.

Its modules, in the order a fit uses them (importers import from the module; this package
re-exports nothing):

- ``records``: what the identifier is fitted on (one record or several, arrays or DataFrames)
  read into records and their simulation data;
- ``orders``: ``output_lags="auto"``, ``input_lags="auto"`` and ``speed="auto"`` chosen by a
  blocked free-run check;
- ``selection``: the reported model, Pareto candidates refined by output error and ranked by
  free run;
- ``linear``: the control engineer's bridge of a fitted identifier (equilibria, linearisation,
  one step, and the model's answer to the steps of a measured record).
"""
