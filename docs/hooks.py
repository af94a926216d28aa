"""MkDocs hooks of the attjax site: the figures drawn at build time, and the notebooks with outputs.

- ``figures/frames.svg``: the inertial, body and orbit frames, drawn by attjax itself
  (``attitude_matrix``, ``CircularOrbit.frame``), so the figure follows the conventions it shows.
- ``figures/benchmarks.svg`` and the benchmark page's tables: drawn from ``docs/bench.json``
  (``benchmark_tables.py``), so that no figure of a run is copied by hand.
- ``notebooks/*.ipynb``: the executed copies the test suite writes (``build/notebooks``); a
  notebook with no copy newer than its source is executed here, once.
"""

import io
import pathlib
import re
import sys

import mkdocs.plugins
from mkdocs.structure.files import File

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import benchmark_tables  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
EXECUTED = ROOT / "build" / "notebooks"


def _svg(fig):
    buffer = io.StringIO()
    fig.savefig(buffer, format="svg", bbox_inches="tight")
    return buffer.getvalue()


def _arrow(ax, v, color, label, width=1.6, origin=(0.0, 0.0, 0.0)):
    ax.quiver(*origin, *v, color=color, linewidth=width, arrow_length_ratio=0.08)
    ax.text(*(1.1 * v[i] + origin[i] for i in range(3)), label, color=color, fontsize=11)


def frames_figure():
    """The inertial frame XYZ, a body frame xyz at ZXZ angles (phi, theta, psi), its momentum, and
    the orbit frame (along-track, -normal, nadir) on an inclined circular orbit."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    import attjax as aj

    fig = plt.figure(figsize=(10, 4.6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    angles = np.radians([35.0, 50.0, 20.0])
    A = np.asarray(aj.zxz_to_matrix(angles))  # rows: the body axes in inertial components
    for i, name in enumerate("XYZ"):
        _arrow(ax, np.eye(3)[i], "0.45", name, width=1.0)
    for i, name in enumerate("xyz"):
        _arrow(ax, A[i], ("tab:red", "tab:green", "tab:blue")[i], name)
    inertia = aj.Inertia(1.0, 1.4, 1.9)
    omega = np.array([0.2, -0.1, 0.9])
    G_body = np.array([inertia.Ix, inertia.Iy, inertia.Iz]) * omega
    G = A.T @ G_body
    _arrow(ax, 0.9 * G / np.linalg.norm(G), "tab:purple", "G", width=2.2)
    ax.set_title(
        "inertial XYZ, body xyz = rows of A (v_B = A v_I)\n"
        "A = R3(psi) R1(theta) R3(phi), (phi, theta, psi) = (35, 50, 20) deg",
        fontsize=9,
    )

    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    orbit = aj.CircularOrbit(radius=7.0e6, inclination=np.radians(50.0), raan=np.radians(30.0), arg_lat0=0.0)
    t = np.linspace(0.0, float(orbit.period), 200)
    path = np.asarray(orbit.radial(t))
    ax2.plot(*path.T, color="0.6", linewidth=1.0)
    for i, name in enumerate("XYZ"):
        _arrow(ax2, 0.7 * np.eye(3)[i], "0.45", name, width=1.0)
    t1 = 0.2 * float(orbit.period)
    where = np.asarray(orbit.radial(t1))
    O = np.asarray(orbit.frame(t1))  # rows: along-track, -normal, nadir
    for i, name in enumerate(("o1 along-track", "o2 = -normal", "o3 nadir")):
        _arrow(ax2, 0.45 * O[i], ("tab:red", "tab:green", "tab:blue")[i], name, origin=tuple(where))
    ax2.set_title("circular orbit (i = 50 deg, RAAN = 30 deg): the orbit frame O", fontsize=9)
    for a, azim in ((ax, -10), (ax2, 0)):
        a.set_box_aspect((1, 1, 1))
        lim = 1.1
        a.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim))
        a.set_axis_off()
        a.view_init(elev=25, azim=azim)
    svg = _svg(fig)
    plt.close(fig)
    return svg


def benchmark_markdown(markdown, bench):
    """The benchmark page with its placeholders filled from ``bench`` (``docs/bench.json``):
    ``{{ table:CASE }}``, ``{{ machine }}`` and the few figures its prose quotes."""
    cases = bench["cases"]
    b4, b6 = cases["B4"]["attjax exact"], cases["B6"]
    astrojax = next(v for k, v in b6.items() if k.startswith("astrojax"))
    b9 = cases["B9"]
    values = {
        "machine": benchmark_tables.machine(bench),
        "notes": bench.get("notes", ""),
        "b4_derivatives": (
            f"A gradient over all rates costs {b4['gradient_cost_vs_forward']:.2g} forward evaluations,"
            f" over the whole state {b4['state_gradient_cost_vs_forward']:.2g},"
            f" a `jvp` {b4['jvp_cost_vs_forward']:.2g}."
        ),
        "b6_fraction_of_b1": benchmark_tables.percent(b6["attjax"]["fraction_of_b1"]),
        "b13_costs": benchmark_tables.b13_costs(cases["B13"]["attjax"]),
        "b6_basilisk": benchmark_tables.times(
            cases["B13"]["attjax"]["b6_rate"]
            / next(v for k, v in cases["B13"].items() if k.startswith("basilisk"))["rate"]
        ),
        "astrojax_wrong": f"{astrojax['torque_diff_as_documented']:.2g}",
        "astrojax_right": f"{astrojax['torque_diff_conjugate']:.1e}",
        "b9_table": "\n".join(
            ["| B9 | seconds | x forward | memory (XLA buffers) |", "|---|---|---|---|"]
            + [
                f"| {name} | {row['seconds']:.3g} | {row['cost_vs_forward']:.3g}x |"
                f" {row['memory_bytes'] / 2**20:.3g} MiB |"
                for name, row in b9.items()
            ]
        ),  # fmt: skip
    }

    def fill(match):
        key = match.group(1)
        if key.startswith("table:"):
            return benchmark_tables.case_table(bench, key.split(":", 1)[1])
        return values[key]

    return re.sub(r"\{\{ ([\w:]+) \}\}", fill, markdown)


def execute_notebook(source):
    """Run a notebook top to bottom (nbclient raises on a failing cell) and keep the executed copy
    in build/notebooks, atomically (the docs never read half a notebook); returns the notebook.
    The test suite runs every notebook through this."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(source, as_version=4)
    NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(source.parent)}}
    ).execute()
    EXECUTED.mkdir(parents=True, exist_ok=True)
    partial = EXECUTED / (source.stem + ".partial")
    nbformat.write(nb, partial)
    partial.replace(EXECUTED / source.name)
    return nb


def executed_notebook(source):
    """The executed copy of a notebook: the test suite's when it is newer than the source, else
    executed now (and kept for the next build)."""
    copy = EXECUTED / source.name
    if not (copy.exists() and copy.stat().st_mtime >= source.stat().st_mtime):
        execute_notebook(source)
    return copy


@mkdocs.plugins.event_priority(100)  # before mkdocs-jupyter turns .ipynb files into pages
def on_files(files, config):
    files.append(File.generated(config, "figures/frames.svg", content=frames_figure()))
    bench = benchmark_tables.load()
    figure = benchmark_tables.rates_figure(bench)
    files.append(File.generated(config, "figures/benchmarks.svg", content=figure))
    for source in sorted((ROOT / "notebooks").glob("*.ipynb")):
        copy = executed_notebook(source)  # a real file (mkdocs-jupyter reads src_dir), in build/
        files.append(
            File(
                f"notebooks/{copy.name}", str(copy.parent.parent), config.site_dir, config.use_directory_urls
            )
        )
    return files


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri == "benchmarks.md":
        return benchmark_markdown(markdown, benchmark_tables.load())
    return markdown
