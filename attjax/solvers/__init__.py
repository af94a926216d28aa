"""The solver layer: the one integration loop, its solvers (RK4, the splittings), terms, observers and status.

It imports the layers below (base, dynamics, analytic) and knows nothing of fits or sweeps.
Its modules are private: the public names are re-exported flat by ``attjax``
(``attjax.X``), and are imported from there.
"""
