"""search layer: the τ_q interval search, the τ̄_v search, the stability margin, the comparison
with the references.

The batch runner (map, sweep, executors, record review, checkpoints, scheduler address) is a
layer of its own, :mod:`dobcert.batch`, above this one. Its old paths
(``dobcert.search.maps`` and the others) still import, as the same module objects, through
the facade's import hook (``dobcert._MOVED``); nothing in this package imports them.
"""
