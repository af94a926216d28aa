"""The sweeps layer: Monte Carlo ensembles with on-the-fly summaries, chunked and resumable.

It imports the solver layer and those below it, never ``attjax.identification`` or ``attjax.io``.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
