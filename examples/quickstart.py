"""Quick start: recover ``y = x0*x1 + tanh(x2)`` from 400 noise-free samples with GPRegressor.

Four independent runs (``n_runs=4``) keep the best: over random_state 0-9, one run found the
law exactly for 7 seeds of 10 and the best of four for 10 of 10 (benchmarks/results/headline.md,
written by ``python -m benchmarks.headline``). Without ``n_runs`` the other seeds end on a close
approximation such as ``x0*x1 + 0.62*x2`` (held-out R^2 0.992).
"""

import numpy as np

from skgp_ehsi import GPRegressor

rng = np.random.default_rng(0)
X = rng.uniform(-2, 2, size=(400, 3))
y = X[:, 0] * X[:, 1] + np.tanh(X[:, 2])
X_test = rng.uniform(-2, 2, size=(400, 3))
y_test = X_test[:, 0] * X_test[:, 1] + np.tanh(X_test[:, 2])

model = GPRegressor(population_size=200, generations=30, n_runs=4, random_state=0).fit(X, y)
print("equation:", model.expression_)
print(f"held-out R^2: {model.score(X_test, y_test):.6f}")
print(model.history_[["best_error", "mean_error", "best_size"]].tail())
