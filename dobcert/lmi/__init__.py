"""lmi layer: the Lyapunov structures and vertex sets, the programs (cvxpy and closed-form conic),
the solvers and the plan, the numpy check, the rational re-check, the box residual, the A_f
programs of Theorem 1 and the bounded-real-lemma programs.

Certificate objects, their files and their verification are a layer of their own,
:mod:`dobcert.certificates`, above this one. Their old paths (``dobcert.lmi.certificate`` for
the Certifier, ``dobcert.lmi.record``, ``dobcert.lmi.certfile``, ``dobcert.lmi.verification``,
``dobcert.lmi.partition``, ``dobcert.lmi.recovery_certificate``, ``dobcert.lmi.shortcuts``)
still import, as the same module objects, through the facade's import hook
(``dobcert._MOVED``); nothing in this package imports them.
"""
