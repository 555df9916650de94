"""Hypothesis strategies for random loops of the paper's class (1)–(9).

A drawn loop is :func:`dobcert.model.examples.synthetic` at drawn dimensions and seed, so the
same systems serve the property tests and the scaling benchmarks.
"""

from hypothesis import strategies as st

from dobcert.model.examples import synthetic


@st.composite
def dims(draw, max_l: int = 5):
    """(ν, n − ν, n̄ − ν, h, l, k, m) with l − k ≥ ν and l ≤ max_l."""
    nu = draw(st.integers(1, 3))
    k = draw(st.integers(0, max(0, max_l - nu - 1)))
    l = draw(st.integers(nu + k, max(nu + k, max_l)))
    return dict(nu=nu, nz=draw(st.integers(0, 2)), nz_bar=draw(st.integers(0, 2)), h=draw(st.integers(0, 2)),
                l=l, k=k, m=draw(st.integers(1, 3)))


@st.composite
def loops(draw, max_l: int = 5, max_uncertain: int = 4):
    """A random valid DOBLoop."""
    d = draw(dims(max_l))
    seed = draw(st.integers(0, 2**31 - 1))
    n_unc = draw(st.integers(1, max_uncertain))
    return synthetic(seed=seed, n_uncertain=n_unc, **d)


def box_samples(loop, n_random: int, rng):
    """Every vertex of the loop's box plus ``n_random`` uniform box points (from ``rng``).

    Written here, apart from dobcert.references.sampled.plant_samples, so that tests sampling the
    exact loop do not depend on the module they check.
    """
    import itertools

    box = loop.plant
    names = [p.name for p in box.parameters]
    fracs = [dict(zip(names, bits)) for bits in itertools.product((0.0, 1.0), repeat=len(names))]
    fracs += [dict(zip(names, rng.uniform(size=len(names)))) for _ in range(n_random)]
    return [box.point_from_fraction(f) for f in fracs]
