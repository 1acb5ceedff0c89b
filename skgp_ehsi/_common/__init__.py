"""What both estimators share: the GP parameter table, input validation, result reporting,
progress, scaling terms and the model-file state.

Its modules (importers import from the module; this package re-exports nothing):

- ``params``: the one table of the GP parameters, their defaults and constraints, and its
  translation into the engine's configuration;
- ``validation``: the input checks beyond scikit-learn's, with messages that name the problem;
- ``results``: engine results as a user reads them (scaled programs, names, tables) and the
  warning about a front of poles;
- ``progress``: what ``verbose`` shows during a fit (a table row per generation, or a bar);
- ``scaling_terms``: which linear-scaling terms the reported model keeps;
- ``model_file``: model files on disk and in memory (bounded reading, the checksum, the limits
  of a fit), for :mod:`skgp_ehsi.persistence`.
"""
