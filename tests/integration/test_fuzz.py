"""Fuzzing of issue 11: malformed configs, CLI arguments and certificates, and mutations of a
valid certificate, with hypothesis.

Properties:

* every malformed input exits 2 with one printable line on stderr and no traceback;
* a mutation whose mathematics fails is never verified, even with its digest recomputed;
  the judge of "fails" is independent of the numeric check: the exact rational check,
  or a published fact (τ_q = 0.04 is unstable on the paper loop, sampled in
  tests/certificates/test_verify.py);
* a mutation that keeps the mathematics valid (P × 2^k in the normal range, a sub-cell,
  a smaller τ̄_v) still verifies;
* cross-check: numeric "verified" implies exact "verified".

Each property has a quick run (the default suite, a few seconds each) and a longer one
marked ``slow`` with ten times the examples.
"""

import copy
import datetime
import json
import math
import os
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dobcert.certificates.certifier import Certificate, verify
from dobcert.core.exceptions import VerificationError
from dobcert.lmi.structure import SYMMETRIC
from dobcert.model.config import MAX_MAGNITUDE

from hostile import CELL, PAPER, assert_one_line_error, base_certificate, edit, failing_edge, run_cli, scale_p, seal

QUICK = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
LONG = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def both(make, quick=QUICK, long=LONG):
    """The property (``make()`` builds a fresh hypothesis test) quick, and ``slow`` with more examples."""
    return quick(make()), pytest.mark.slow(long(make()))


def in_tmp(name: str, data) -> str:
    """Write ``data`` to a fresh temporary file; returns its path (removed at exit by the OS)."""
    fd, path = tempfile.mkstemp(suffix=name)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data if isinstance(data, bytes) else data.encode("utf-8"))
    return path


# ----------------------------------------------------------------------------- TOML values


def toml_string(s: str) -> str:
    out = []
    for c in s:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def toml(v) -> str:
    """A TOML literal for ``v`` (str, bool, int, float, date, list, dict)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (datetime.date, datetime.datetime, datetime.time)):
        return v.isoformat()
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_string(k)} = {toml(x)}" for k, x in v.items()) + " }"
    return "[" + ", ".join(toml(x) for x in v) + "]"


#: (section, key, what the paper config holds there) for every value of the paper config
PAPER_VALUES = [("plant", "g", [1.0, 4.0]), ("plant", "F2", [0.0, [-3.0, -2.0]]), ("plant", "nu", 2),
                ("nominal", "g", 1.0), ("nominal", "F2", [0.0, -3.0]), ("controller", "D", 3.0),
                ("controller", "H", 3.0), ("qfilter", "a", [1.0, 2.0]), ("qfilter", "c", [1.0]),
                ("unmodeled", "A", [[0.0, 1.0], [-1.0, -2.0]]), ("unmodeled", "B", [0.0, 1.0]),
                ("unmodeled", "C", [1.0, 0.0]), ("unmodeled", "tau_max", 0.02)]

#: Values that are wrong wherever a number, interval, vector or matrix belongs
not_a_number = st.one_of(
    st.text(max_size=12), st.booleans(), st.dates(), st.datetimes(), st.times(),
    st.integers(min_value=int(MAX_MAGNITUDE) + 1, max_value=10**400), st.integers(max_value=-int(MAX_MAGNITUDE) - 1),
    st.floats(min_value=MAX_MAGNITUDE * 1.0001, allow_infinity=True),
    st.just(float("nan")), st.dictionaries(st.text(min_size=1, max_size=3), st.integers(0, 3), max_size=2),
)


def _replace_one_leaf(value, bad, path):
    """``value`` with one leaf number (chosen by ``path``, a list of indices) replaced by ``bad``."""
    if not isinstance(value, list) or not value:
        return bad
    i = path[0] % len(value) if path else 0
    out = list(value)
    out[i] = _replace_one_leaf(value[i], bad, path[1:])
    return out


@st.composite
def malformed_configs(draw):
    section, key, value = draw(st.sampled_from(PAPER_VALUES))
    bad = draw(not_a_number)
    if draw(st.booleans()):  # the whole value, or one number inside it
        value = _replace_one_leaf(value, bad, draw(st.lists(st.integers(0, 3), max_size=3)))
    else:
        value = bad
    return edit(PAPER, section, key, toml(value)), f"{section}.{key}"


def check_refused(data) -> str:
    """Run ``dobcert check`` on a file holding ``data``; it must be refused in one line naming the file."""
    path = in_tmp(".toml", data)
    try:
        rc, out, err = run_cli(["check", path])
    finally:
        os.unlink(path)
    assert_one_line_error(rc, out, err, names=path)
    return err


def _malformed_config_exits_2(case):
    text, key = case
    assert key in check_refused(text)  # the message names the key


test_malformed_config_exits_2, test_malformed_config_exits_2_long = both(
    lambda: given(malformed_configs())(_malformed_config_exits_2))


def _unknown_key_is_one_safe_line(key):
    check_refused(edit(PAPER, "controller", toml_string(key), "1.0"))


test_unknown_key_is_one_safe_line, test_unknown_key_is_one_safe_line_long = both(lambda:
    given(st.text(min_size=1, max_size=30).filter(lambda k: k not in {"A", "B", "C", "D", "E", "H"}))(
        _unknown_key_is_one_safe_line))


def _random_bytes_are_not_a_config(data):
    check_refused(data)


test_random_bytes_are_not_a_config, test_random_bytes_are_not_a_config_long = both(lambda:
    given(st.binary(max_size=200) | st.text(max_size=200).map(str.encode))(_random_bytes_are_not_a_config))


# ----------------------------------------------------------------------------- CLI numbers


def _positive_finite(text: str) -> bool:
    try:
        x = float(text)
    except ValueError:
        return False
    return math.isfinite(x) and x > 0


bad_numbers = st.one_of(st.text(max_size=10), st.floats(max_value=0.0).map(repr), st.sampled_from(
    ["nan", "inf", "-inf", "1e999", "0", "-0", "--1", "1e-400", "0x10", "1,5", "٣"])).filter(
    lambda s: not _positive_finite(s))

NUMBER_FLAGS = [(["analytic"], "--tau-v-max", []), (["certify"], "--tau-v-max", ["--tau-q", "0.1", "0.12"]),
                (["simulate", "--tau-q", "0.1"], "--t-final", []), (["simulate", "--tau-q", "0.1"], "--dt", []),
                (["simulate"], "--tau-q", []), (["simulate", "--tau-q", "0.1"], "--max-steps", [])]


def _bad_number_flag_exits_2(where, text):
    head, flag, tail = where
    rc, out, err = run_cli([*head, f"{flag}={text}", *tail])
    assert_one_line_error(rc, out, err, names=flag)


test_bad_number_flag_exits_2, test_bad_number_flag_exits_2_long = both(lambda:
    given(st.sampled_from(NUMBER_FLAGS), bad_numbers)(_bad_number_flag_exits_2))


# ----------------------------------------------------------------------------- certificates


@pytest.fixture(scope="module")
def base():
    return base_certificate()


def leaves(d, prefix=()):
    """Every (path, value) of a JSON tree, lists and objects included."""
    yield prefix, d
    if isinstance(d, dict):
        for k, v in d.items():
            yield from leaves(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from leaves(v, (*prefix, i))


def put(d, path, value):
    d = copy.deepcopy(d)
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return d


def json_kind(v) -> str:
    return "bool" if isinstance(v, bool) else "number" if isinstance(v, (int, float)) else type(v).__name__


wrong_json = st.one_of(st.text(max_size=8), st.booleans(), st.none(), st.integers(-5, 5),
                       st.floats(allow_nan=False, allow_infinity=False), st.lists(st.integers(0, 2), max_size=2),
                       st.dictionaries(st.text(max_size=3), st.integers(0, 2), max_size=2))


def _verify_dict(d, exact=False):
    path = in_tmp(".json", json.dumps(d))
    try:
        return path, run_cli(["verify", path, *(["--exact"] if exact else [])])
    finally:
        os.unlink(path)


def _type_changed_field_is_refused(base, data):
    # null fields (optional numbers) are left out: a number there is well-formed
    paths = [(p, v) for p, v in leaves(base) if p and p[0] != "digest" and v is not None]
    path, base_value = data.draw(st.sampled_from(paths))
    new = data.draw(wrong_json.filter(lambda v: json_kind(v) != json_kind(base_value) and v not in ("inf", "-inf")
                                      and not (v is None and isinstance(base_value, (int, float)))))
    d = put(base, path, new)
    if data.draw(st.booleans()):
        seal(d)  # a recomputed digest changes nothing: the field is still wrong
    file, (rc, out, err) = _verify_dict(d)
    # malformed: exit 2 naming the file; or read and refused as a verdict (e.g. a list of the
    # right kind of elements in a place that then fails the check): never verified, never internal
    assert rc in (1, 2), (path, new, rc, out, err)
    if rc == 2:
        assert_one_line_error(rc, out, err, names=file)


test_type_changed_field_is_refused, test_type_changed_field_is_refused_long = both(lambda:
    given(data=st.data())(_type_changed_field_is_refused))


@QUICK
@given(digest=st.text("0123456789abcdef", min_size=64, max_size=64) | st.text(max_size=70))
def test_any_other_digest_is_refused(base, digest):
    """The digest is checked (tamper evidence): any other value, or none, is not verified."""
    report = _ok(base | {"digest": digest})
    assert (report.ok, bool(report.reasons)) == ((True, False) if digest == base["digest"] else (False, True))


# ----------------------------------------------------------------------------- mathematics


def _ok(d, exact=False):
    return verify(Certificate.from_dict(d), exact=exact)


def _scaled_valid_p_verifies(base, k):
    d = seal(scale_p(copy.deepcopy(base), k) | {"margins": {}})
    report = _ok(d)
    assert report.ok, (k, report.reasons)


def _admissible_k(base):
    """The powers of two that keep every entry of the base P normal and finite."""
    vals = [abs(x) for _, x in leaves(base["lyapunov"]) if isinstance(x, float) and x]
    lo = math.ceil(math.log2(2.2250738585072014e-308 / min(vals)))
    hi = math.floor(math.log2(1.7976931348623157e308 / max(vals)))
    return lo, hi


def test_p_times_a_power_of_two_still_verifies(base):
    lo, hi = _admissible_k(base)
    assert lo < -900 and hi > 900  # the paper P spans ten decades; the range is wide
    for k in (lo, lo + 1, -1, 1, 2, hi - 1, hi):
        _scaled_valid_p_verifies(base, k)


@QUICK
@given(k=st.integers(-1074 - 60, 1023))
def test_p_times_any_power_of_two_is_verified_only_when_normal(base, k):
    """Inside the normal range it verifies; below, it is refused with a reason; above, the
    entries overflow to inf and the certificate is malformed. Never a false 'verified'."""
    lo, hi = _admissible_k(base)
    d = seal(scale_p(base, k) | {"margins": {}})
    if k > hi:
        with pytest.raises(VerificationError, match="must be finite"):
            Certificate.from_dict(d)
        return
    report = _ok(d)
    if lo <= k:
        assert report.ok, (k, report.reasons)
    else:
        assert not report.ok and report.reasons


sub_cells = st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0.01, 1)).map(
    lambda t: (CELL[0] + (CELL[1] - CELL[0]) * min(t[:2]), CELL[0] + (CELL[1] - CELL[0]) * max(t[:2]), t[2]))


def _sub_cell_still_verifies(base, cell):
    a, b, frac = cell
    d = seal(copy.deepcopy(base) | {"tau_q": [a, b], "tau_v_max": base["tau_v_max"] * frac, "margins": {}})
    report = _ok(d)
    assert report.ok, (cell, report.reasons)


test_sub_cell_still_verifies, test_sub_cell_still_verifies_long = both(lambda:
    given(cell=sub_cells)(_sub_cell_still_verifies), quick=settings(QUICK, max_examples=20))


def test_mutations_that_break_the_mathematics_are_never_verified(base):
    """Each with its digest recomputed; each is wrong for a reason independent of the check."""
    neg = scale_p(base, 0)
    neg["lyapunov"]["terms"] = [{k: [[-x for x in r] for r in m] for k, m in t.items()}
                                for t in neg["lyapunov"]["terms"]]
    mutations = {
        "cell reaching the unstable tau_q = 0.04": base | {"tau_q": [0.04, CELL[1]], "margins": {}},
        "failing P rescaled to subnormal": scale_p(base | {"tau_q": [failing_edge(), CELL[1]], "margins": {}}, -1056),
        "-P (P E not positive)": neg | {"margins": {}},
        "P = 0": scale_p(base, -1200) | {"margins": {}},
        "one term of P dropped": base | {"lyapunov": base["lyapunov"] | {"terms": base["lyapunov"]["terms"][:-1]}},
        "method says common, P is pdlf": base | {"method": "common"},
        "fingerprint of another loop": base | {"fingerprint": "0" * 64},
        "margins overstated": base | {"margins": {k: abs(v) * 2 + 1 for k, v in base["margins"].items()}},
        "status infeasible": base | {"status": "infeasible"},
        "embedded loop edited (g box widened; fingerprint differs)":
            base | {"loop": base["loop"] | {"plant": base["loop"]["plant"] | {"g": [0.5, 4.0]}}},
    }
    for name, d in mutations.items():
        report = _ok(seal(copy.deepcopy(d)))
        assert not report.ok and report.reasons, name


def _perturbed(base, data):
    """Numeric 'verified' implies exact 'verified' (the cross-check), for P, the cell or τ̄_v edited."""
    d = copy.deepcopy(base) | {"margins": {}}
    what = data.draw(st.sampled_from(["entry", "cell", "tau_v_max"]))
    rel = data.draw(st.sampled_from([1e-12, 1e-9, 1e-6, 1e-3, 1.0]) | st.floats(-2, 2))
    if what == "entry":
        terms = d["lyapunov"]["terms"]
        i = data.draw(st.integers(0, len(terms) - 1))
        block = data.draw(st.sampled_from(sorted(terms[i])))
        m = terms[i][block]
        r, c = data.draw(st.integers(0, len(m) - 1)), data.draw(st.integers(0, len(m[0]) - 1))
        m[r][c] = m[r][c] * (1 + rel) + rel * 1e-3
        if block in SYMMETRIC and r != c:
            m[c][r] = m[r][c]  # keep it symmetric: else the asymmetry alone refuses it
    elif what == "cell":  # widen either end (a cell that grows may stop holding)
        a, b = d["tau_q"]
        d["tau_q"] = [a / (1 + abs(rel)), b] if data.draw(st.booleans()) else [a, b * (1 + abs(rel))]
    else:
        d["tau_v_max"] = d["tau_v_max"] * (1 + abs(rel))
    seal(d)
    report = _ok(d, exact=True)
    if report.ok:
        assert report.exact is True
    else:
        assert report.reasons


test_numeric_verified_implies_exact_verified, test_numeric_verified_implies_exact_verified_long = both(lambda:
    given(data=st.data())(_perturbed), quick=settings(QUICK, max_examples=12), long=settings(LONG, max_examples=120))
