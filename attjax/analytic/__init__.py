"""The analytic layer: the closed forms and the exact (elliptic) solution of free rotation.

It imports ``attjax.base``, ``attjax.dynamics`` and ``attjax.elliptic``; it integrates nothing.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
