"""The I/O layer: CCSDS attitude ephemeris (AEM) files and CSV spin histories.

It imports ``attjax.base``, ``attjax.dynamics`` and ``attjax.identification`` (its ``History``).
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
