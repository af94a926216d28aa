"""The base layer: validation, numerics, pytrees, checkpoints and compiled programs.

It imports nothing else of attjax.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
