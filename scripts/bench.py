"""Benchmark attjax against its peers, side by side in one run.

    python scripts/bench.py                 # every case, full size
    python scripts/bench.py --quick         # smaller problems: a few minutes
    python scripts/bench.py --cases B1,B6   # a subset

Each case is a module of ``scripts/benchmarks/`` (its README says what each one compares).
Results go to ``bench.json``: the machine, the configuration, and per case each
implementation's rate, its ratio to attjax and how far its answer is from attjax's.
"""

import argparse
import json
import pathlib

from benchmarks import (
    b01_propagation,
    b03_sweeps,
    b04_exact,
    b05_principal_fit,
    b05b_tensor_fit,
    b06_torqued,
    b07_splitting_cost,
    b08_work_precision,
    b09_reverse_mode,
    b10_crossover,
    b11_long_horizons,
    b12_first_call,
    b13_magnetic,
)
from benchmarks.common import DT, comma_list, machine

CASES = {
    "B1": lambda options: b01_propagation.report("B1", options),
    "B2": lambda options: b01_propagation.report("B2", options),
    "B3": b03_sweeps.report,
    "B4": b04_exact.report,
    "B5": b05_principal_fit.report,
    "B5b": b05b_tensor_fit.report,
    "B6": b06_torqued.report,
    "B7": b07_splitting_cost.report,
    "B8": b08_work_precision.report,
    "B9": b09_reverse_mode.report,
    "B10": b10_crossover.report,
    "B11": b11_long_horizons.report,
    "B12": b12_first_call.report,
    "B13": b13_magnetic.report,
}


def parser():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add = parser.add_argument
    add("--quick", action="store_true", help="smaller problems and subsets")
    add("--bodies", type=int, default=10_000, help="B1, B2, B6's bodies")
    add("--steps", type=int, default=2_000, help="B1, B2's steps")
    add("--json", type=pathlib.Path, default=pathlib.Path("bench.json"))
    add("--figure", type=pathlib.Path, default=pathlib.Path("work_precision.png"), help="B8's diagram")
    add("--horizons", default="1e6,1e8", help="B8's horizons in seconds (--quick: 1e5)")
    add("--methods", default="", help="B8: comma-separated label prefixes to run besides RK4 (default: all)")
    add("--problems", default="", help="B8: comma-separated subset of tumbler,libration (default: both)")
    add("--b11-horizons", default="1e7,1e8", help="B11's horizons in seconds (--quick: 1e5)")
    add("--no-libration", action="store_true", help="B11: the tumbler only")
    add("--b12-baseline", help="B12: also measure this commit (a worktree), in the same run")
    add("--cases", default=",".join(CASES), help=f"comma-separated subset of {','.join(CASES)}")
    return parser


def main(argv=None):
    options = parser().parse_args(argv)
    canonical = {case.upper(): case for case in CASES}
    cases = comma_list(options.cases, lambda c: canonical.get(c.strip().upper(), c.strip()))
    unknown = sorted(set(cases) - set(CASES))
    if unknown:
        parser().error(f"unknown cases {unknown}; choose from {','.join(CASES)}")
    options.repeats = 2 if options.quick else 5
    results = {
        "machine": machine(),
        "config": {"bodies": options.bodies, "steps": options.steps, "dt": DT, "dtype": "float64",
                   "quick": options.quick},
        "cases": {},
    }  # fmt: skip
    for case in CASES:
        if case in cases:
            results["cases"][case] = CASES[case](options)
            options.json.write_text(json.dumps(results, indent=2))  # what has run, should a later case fail
    print(f"\nwrote {options.json}")


if __name__ == "__main__":
    main()
