"""The dynamics layer: states and their representations, inertia, torques and the right-hand sides.

It imports only ``attjax.base`` (and ``attjax.typing``): the dynamics never integrate.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
