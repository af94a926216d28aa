"""One process of a two-process sweep on localhost (run by test_sweep's multi-host test):
``python multihost_worker.py PROCESS_ID PORT DIR [EXIT_AFTER]``. Each process has one CPU
device and joins the other through ``jax.distributed`` with gloo's CPU collectives; both run
the same sweep into the checkpoint ``DIR/checkpoint``. Process 0 writes the summaries to
``DIR/summaries.npz`` and the body counts its progress reported to ``DIR/progress_0.json``.
With ``EXIT_AFTER``, process 1 dies (``os._exit``) once that many bodies are done.
``python multihost_worker.py one PATH`` runs the same sweep in one process, into ``PATH``."""

import json
import os
import sys

import jax
import numpy as np

IY_IX = np.linspace(0.8, 1.2, 5)
IZ_IX = 0.26
OMEGA0 = [[0.0246, 0.01, 0.0], [0.02, 0.0, 0.01]]
STEPS = dict(dt=1.0, n_steps=500, chunk_size=4)  # 10 bodies in 3 chunks


def main(process_id, port, directory, exit_after=None):
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(f"localhost:{port}", num_processes=2, process_id=process_id)
    import attjax as aj

    reported = []

    def progress(done, total):
        reported.append(done)
        if exit_after is not None and process_id == 1 and done >= exit_after:
            os._exit(3)  # a crash: no clean-up, no shutdown of the distributed runtime

    res = aj.sweep(IY_IX, IZ_IX, OMEGA0, checkpoint=os.path.join(directory, "checkpoint"), progress=progress,
                   **STEPS)  # fmt: skip
    if process_id == 0:
        np.savez(os.path.join(directory, "summaries.npz"), **res.summaries)
        with open(os.path.join(directory, "progress_0.json"), "w") as f:
            json.dump(dict(devices=len(jax.devices()), reported=reported), f)


def one_process(path):
    import attjax as aj

    np.savez(path, **aj.sweep(IY_IX, IZ_IX, OMEGA0, **STEPS).summaries)


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)
    if sys.argv[1] == "one":
        one_process(sys.argv[2])
    else:
        main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], *(int(x) for x in sys.argv[4:]))
