"""The identification layer: the inertia from rate or attitude telemetry (History, models, fit).

It imports the solver layer and those below it, never ``attjax.sweeps`` or ``attjax.io``.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
