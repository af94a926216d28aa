"""The benchmark figures of the README and the docs, drawn from ``docs/bench.json`` (a run of
``scripts/bench.py``), so that no figure is copied by hand.

    python docs/benchmark_tables.py           # print the README's headline table
    python docs/benchmark_tables.py --readme  # write it into README.md, between its markers

The docs' benchmark page gets a table per case (``case_table``) and a chart of the rates
(``rates_figure``) at each build; ``tests/test_docs.py`` checks that the README's table is the
one this module renders from the JSON.
"""

import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
BENCH = ROOT / "docs" / "bench.json"
START, END = "<!-- bench-table:start -->", "<!-- bench-table:end -->"
DIFFERENCES = {
    "max_diff_vs_attjax": "final state vs attjax",
    "max_diff_vs_attjax_rigid": "final state vs attjax (rigid)",
    "max_attitude_diff_vs_attjax_rigid": "attitude vs attjax (rigid)",
    "max_attitude_diff_vs_exact": "attitude vs exact",
}


def load(path=BENCH):
    return json.loads(pathlib.Path(path).read_text())


def rate(x):
    """``9.3e7`` style, two significant digits."""
    mantissa, exponent = f"{x:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def times(x):
    return f"{x:.3g}x" if x < 100 else f"{x:,.0f}x"


def percent(x):
    return f"{100 * x:.0f}%"


def headline(bench):
    """The README's table: each headline case, attjax's figure and its ratios to the peers."""
    c = bench["cases"]
    b1, b4, b5, b5b, b6, b13 = (c[k] for k in ("B1", "B4", "B5", "B5b", "B6", "B13"))
    exact, rk4 = b4["attjax exact"], b4["attjax RK4 (dt = 1 s)"]
    fit, fit_t = (next(v for k, v in case.items() if k.startswith("attjax")) for case in (b5, b5b))

    def peer(case, prefix):
        return next(v for k, v in case.items() if k.startswith(prefix))["attjax_speedup"]

    speedup = {name: times(row["attjax_speedup"]) for name, row in b1.items()}
    scipy_b5 = (
        peer(b5, "scipy least_squares + solve_ivp (ratios"),
        peer(b5, "scipy least_squares + solve_ivp (attjax"),
    )
    scipy_b5b = (peer(b5b, "scipy least_squares on"), peer(b5b, "scipy least_squares + solve_ivp"))
    rows = [
        ("B1: torque-free RK4, 10,000 bodies x 2,000 steps", f"{rate(b1['attjax']['rate'])} body-steps/s",
         f"numpy {speedup['numpy']}, diffrax {speedup['diffrax']}, scipy DOP853 {speedup['scipy_dop853']}; "
         f"at {percent(b1['attjax']['fraction_of_native_c'])} of a SIMD C kernel"),
        ("B4: the exact solution, 10,000 bodies x 1,000 times", f"{rate(exact['rate'])} states/s, exact",
         f"RK4 at the same times {times(exact['rate'] / rk4['rate'])} "
         f"(and {rk4['max_attitude_diff_vs_exact']:.0e} off)"),
        ("B5: 1,000 principal-ratio fits, no guess", f"{1e3 * fit['seconds_per_fit']:.3g} ms per fit",
         f"scipy `least_squares` + `solve_ivp` {times(scipy_b5[0])} (from 10% off), "
         f"{times(scipy_b5[1])} (from attjax's start)"),
        ("B5b: 1,000 tensor fits with a gyro bias, uneven times",
         f"{1e3 * fit_t['seconds_per_fit']:.3g} ms per fit",
         f"scipy LM on attjax's jitted model {times(scipy_b5b[0])}, on `solve_ivp` {times(scipy_b5b[1])}"),
        ("B6: 10,000 gyrostats under gravity gradient, 6,000 steps",
         f"{rate(b6['attjax']['rate'])} body-steps/s",
         f"diffrax {times(b6['diffrax']['attjax_speedup'])}, astrojax {times(peer(b6, 'astrojax'))}, "
         f"Basilisk {times(peer(b6, 'basilisk'))}; "
         f"at {percent(b6['attjax']['fraction_of_native_c'])} of a SIMD C kernel"),
        ("B13: 10,000 CubeSats, J2 orbit, gravity gradient and a dipole in IGRF, 6,000 steps",
         f"{rate(b13['attjax']['rate'])} body-steps/s",
         f"diffrax {times(b13['diffrax']['attjax_speedup'])}, Basilisk {times(peer(b13, 'basilisk'))}; "
         f"at {percent(b13['attjax']['fraction_of_b6'])} of B6's rate"),
    ]  # fmt: skip
    lines = ["| benchmark (float64) | attjax | attjax against its peers: times faster |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def b13_costs(row):
    """B13's split of attjax's step, in words: what the field and IGRF cost, and the compile."""
    return (
        f"attjax runs at {percent(row['fraction_of_b6'])} of B6's rate in the same run. The residual dipole "
        f"in IGRF takes {percent(row['field_fraction_of_step'])} of its step, and IGRF itself, beyond a "
        f"centred dipole, {100 * row['igrf_fraction_of_step']:.1f}%: every body shares the orbit, so the "
        f"field is evaluated once per stage for all of them. It compiles in {row['compile_seconds']:.1f} s"
    )


def machine(bench):
    m = bench["machine"]
    return f"{m['processor'] or m['platform']}, {m['cpu_count']} cores, jax {m['jax']}, Python {m['python']}"


def case_table(bench, case):
    """One case's rows as a markdown table: rate or time per fit, attjax's ratio, agreement."""
    rows = bench["cases"][case]
    per_fit = any("seconds_per_fit" in r for r in rows.values())
    unit = "ms per fit" if per_fit else ("states/s" if case == "B4" else "body-steps/s")
    lines = [f"| {case} | {unit} | attjax is | agreement | measured on |", "|---|---|---|---|---|"]
    for name, row in rows.items():
        if not isinstance(row, dict) or not ("rate" in row or "seconds_per_fit" in row):
            continue
        value = f"{1e3 * row['seconds_per_fit']:.3g}" if per_fit else rate(row["rate"])
        ratio = times(row["attjax_speedup"]) if "attjax_speedup" in row else "-"
        agreement = "; ".join(f"{row[k]:.1e} ({what})" for k, what in DIFFERENCES.items() if k in row) or "-"
        size = (f"{row['fits']} fits" if "fits" in row else
                f"{row['bodies']:,} bodies x {row['steps']:,} steps" if "steps" in row else "-")  # fmt: skip
        lines.append(f"| {name} | {value} | {ratio} | {agreement} | {size} |")
    return "\n".join(lines)


def rates_figure(bench, cases=("B1", "B2", "B6")):
    """A bar chart of each implementation's body-steps per second in ``cases`` (log scale), as SVG."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.4), sharex=True)
    for ax, case in zip(axes, cases, strict=True):
        rows = {k: v for k, v in bench["cases"][case].items() if isinstance(v, dict) and "rate" in v}
        names = list(rows)
        ax.barh(range(len(names)), [rows[k]["rate"] for k in names],
                color=["tab:blue" if k == "attjax" else "0.6" for k in names])  # fmt: skip
        ax.set_yticks(range(len(names)), [k.split(" (")[0] for k in names], fontsize=8)
        ax.invert_yaxis()
        ax.set_xscale("log")
        ax.set_title(case, fontsize=10)
        ax.grid(axis="x", which="major", alpha=0.3)
    axes[len(cases) // 2].set_xlabel("body-steps per second (float64)")
    fig.tight_layout()
    buffer = io.StringIO()
    fig.savefig(buffer, format="svg", bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def readme_with_headline(readme, bench):
    """``readme`` with the text between its bench-table markers replaced by ``headline(bench)``."""
    head, rest = readme.split(START)
    _, tail = rest.split(END)
    return f"{head}{START}\n{headline(bench)}\n{END}{tail}"


if __name__ == "__main__":
    bench = load()
    if sys.argv[1:] == ["--readme"]:
        path = ROOT / "README.md"
        path.write_text(readme_with_headline(path.read_text(), bench))
    else:
        print(headline(bench))
