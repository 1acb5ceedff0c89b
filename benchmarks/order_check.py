"""The order check on every measured record, every simulated plant and the bundled arm: how
many structures it could score, the orders it chose, and whether ``fit`` warned that they rest
on few structures.

The automatic lags of :class:`~skgp_ehsi.GPSystemIdentifier` come from a blocked free-run
check of the model linear in the regressors (fitted on one half of the estimation data,
simulated on the other). Where most structures diverge there, ``fit`` warns
(:class:`~skgp_ehsi.OrderCheckWarning`). The orders do not depend on the evolution budget, so
each record is fitted once with a tiny one (population 20, one generation, seed 0) and its
``orders_`` read. Usage::

    python -m benchmarks.order_check

It writes ``benchmarks/results/order_check.md``.
"""

from __future__ import annotations

import argparse
import datetime
import platform
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks import simulated
from benchmarks.arm_terms import SPEED_TIME_CONSTANT
from benchmarks.measured import RECORDS, load, package_versions
from benchmarks.report import md_table

OUTPUT = Path(__file__).resolve().parent / "results" / "order_check.md"
ARM = "bundled arm (train)"


def check(name: str) -> dict:
    """The order check's counts and choice on one record, and the warning if ``fit`` gave
    one."""
    from skgp_ehsi import GPSystemIdentifier, OrderCheckWarning

    model = GPSystemIdentifier(population_size=20, generations=1, random_state=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if name == ARM:
            from skgp_ehsi.datasets import load_actuator_records

            model.set_params(speed_time_constant=SPEED_TIME_CONSTANT)
            model.fit(load_actuator_records()["train"])
        else:
            parts = simulated.record(name) if name in simulated.PLANTS else load(name)
            model.fit(parts["u_est"][:, None], parts["y_est"])
    table = model.orders_
    warned = [str(w.message) for w in caught if issubclass(w.category, OrderCheckWarning)]
    return {"record": name, "structures": len(table), "fitted": int(table["fitted"].sum()),
            "scored": int(np.isfinite(table["free_run_rms"]).sum()),
            "output lags": model.output_lags_, "input lags": model.input_lags_,
            "warned": "yes" if warned else "no"}


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", default=",".join((*RECORDS, *simulated.PLANTS, ARM)))
    parser.add_argument("--output", default=str(OUTPUT))
    args = parser.parse_args(argv)
    rows = [check(name) for name in args.records.split(",")]
    command = "python -m benchmarks.order_check" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:]))
    text = (f"# The order check: structures scored and warnings\n\n"
            f"Written by `{command}` on {datetime.date.today()} ({platform.machine()}, Python "
            f"{platform.python_version()}; {package_versions()}).\n\n"
            "`fitted`: structures whose check model could be fitted on both halves (the "
            "one-step rows its parameters need, and a least-squares fit the identifier "
            "accepts); `scored`: those whose free run on the other half stayed in the band; "
            "`fit` warns (`OrderCheckWarning`) where fewer than half of the fitted structures "
            "are scored.\n\n"
            + md_table(pd.DataFrame(rows)) + "\n")
    Path(args.output).write_text(text)
    print(text)
    return rows


if __name__ == "__main__":
    main()
