"""Numeric limits of the model that the command line checks before anything heavy loads.

Kept in ``core`` (no numpy) so that the CLI's argument parsers can refuse an impossible
value in the time it takes to parse it; :mod:`dobcert.core.validate` re-exports them.

>>> MIN_TIME_CONSTANT < 1.0 < MAX_TIME_CONSTANT
True
"""

__all__ = ["MIN_TIME_CONSTANT", "MAX_TIME_CONSTANT", "MIN_RTOL"]

#: The time constants the model can mean: every τ_q, τ_v and τ̄_v lies in
#: [MIN_TIME_CONSTANT, MAX_TIME_CONSTANT]. The realization (7) divides the Q-filter
#: coefficients by τ_q^(l−i) and takes A_q^ν, so its entries are of order 1/τ_q^(l+ν)
#: (README, "Known limits"): the paper loop (l = 2, ν = 2) already has entries of 1e302
#: at τ_q = 1e-100 and overflows at 1e-300; at 1e300 the fast states' entries underflow
#: to 0 and the pencil is singular (certify ran for minutes). Within these limits and
#: the loop data's own limit (MAX_MAGNITUDE) every entry stays inside the float range
#: for l + ν up to 20 (1e-12 ** -20 = 1e240). The upper end is the slowest time scale
#: loop data of magnitude 1e6 describes; the lower end is config.MIN_TAU_MAX.
MIN_TIME_CONSTANT = 1e-12
#: See :data:`MIN_TIME_CONSTANT`.
MAX_TIME_CONSTANT = 1e6
#: Smallest relative tolerance of a search: 1e-12 is about 4500 ulps, so every bisection
#: step still halves a gap between distinct doubles (at 1e-300 the midpoint of two
#: neighbouring doubles is one of them, and a bisection loops for ever).
MIN_RTOL = 1e-12
