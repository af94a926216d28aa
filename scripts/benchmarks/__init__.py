"""attjax's benchmarks: one module per case, each measuring attjax and its peers side by side
in one run. ``scripts/bench.py`` runs them (``--cases``, ``--quick``) and writes ``bench.json``;
``scripts/benchmarks/README.md`` says what each case compares. Every case runs in float64."""

import jax

jax.config.update("jax_enable_x64", True)
