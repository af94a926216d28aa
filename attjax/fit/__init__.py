"""The fit layer: inertia identification from rate or attitude telemetry.

It imports the solver layer and those below it, never ``attjax.sweep`` or ``attjax.io``.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
