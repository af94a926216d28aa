"""The I/O layer: CCSDS attitude ephemeris (AEM) files.

It imports ``attjax.base`` and ``attjax.dynamics``.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
