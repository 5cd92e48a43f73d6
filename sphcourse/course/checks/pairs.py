r"""``check_pairs``: a student's pair search by numpy broadcasting (the manual's tip, Algorithm 1).

The student's function gets positions and the smoothing length and returns the pairs of
particles inside the kernel's support, :math:`|x_i - x_j| \le 2 h_{ij}` for the cubic
spline, with :math:`h_{ij} = (h_i + h_j)/2` (Eqn. 7). The check runs it on the Table 1
particles around the discontinuity (two spacings), on unsorted random particles and, on
request, in 2-D/3-D and with a smoothing length per particle, and compares the pairs with
the distances. One function per mistake recognised: the i = j self-pair included (or left
out where it is wanted), a pair listed twice, each pair counted twice or once, the support
h instead of 2 h (or another radius), h_i instead of h_ij, pairs missing across the change
of spacing at x = 0, neighbours taken by index instead of distance; :func:`check_pairs`
only drives them.

The course's convention (:func:`sphcourse.solver.neighbours.find_pairs` and
``neighbour_lists``): the search leaves out j = i. The density's self term
:math:`m_i W(0, h)` is added on its own, and in the forces the i = j term is zero
(:math:`\nabla_i W_{ii} = 0`) or, written as :math:`x_{ij}/|x_{ij}|`, 0/0. Index arrays
hold each pair once (i < j, as chapter 2's ``pairs_broadcast``); a neighbour list or a
boolean matrix holds every pair in both directions. No test pair sits exactly at
r = 2 h_ij: the manual does not say whether that pair is in, and the cubic spline and its
gradient are zero there, so ``<`` and ``<=`` are both right.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.course.checks._common import CheckReport, call_error, check_dim, need_callable, quiet

#: the forms an answer may take, as the messages list them
FORMS = ("a tuple (i, j) of two integer arrays (each pair once, i < j, as chapter 2's pairs_broadcast), "
         "an integer array of shape (n_pairs, 2) (np.argwhere), a boolean (N, N) matrix "
         "(mask[i, j]: j is a neighbour of i), or a list of N neighbour lists")


# --------------------------------------------------------------------------- the test cases
@dataclass
class _Case:
    """Positions, smoothing lengths and the distances of one test."""

    name: str
    x: np.ndarray                    # (N,) in 1-D, (N, d) otherwise
    h: np.ndarray                    # (N,), the h of each particle
    support: float
    h_arg: Any                       # what the student's function gets: a float or the array
    sorted_1d: bool = False
    interface: float | None = None   # x where the spacing changes (Table 1: x = 0)

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.x.shape[0]

    def q(self, hpair: str = "ij") -> np.ndarray:
        """r_ij / h_pair for all pairs; ``hpair`` is "ij" (Eqn. 7), "min" or "max"."""
        xx = self.x if self.x.ndim == 2 else self.x[:, None]
        r = np.sqrt(np.sum((xx[:, None, :] - xx[None, :, :]) ** 2, axis=-1))
        hi, hj = self.h[:, None], self.h[None, :]
        hp = {"ij": 0.5 * (hi + hj), "min": np.minimum(hi, hj), "max": np.maximum(hi, hj)}[hpair]
        return r / hp

    def within(self, hpair: str = "ij", radius: float | None = None) -> set:
        """The pairs (i < j) with r_ij <= radius * h_pair (default: the support)."""
        i, j = np.nonzero(np.triu(self.q(hpair) <= (radius or self.support), k=1))
        return set(zip(i.tolist(), j.tolist(), strict=True))


def _keep_off_the_boundary(x: np.ndarray, h: float, support: float) -> float:
    """``h``, nudged until no pair is within 1e-6 (relative) of r = support * h."""
    xx = x if x.ndim == 2 else x[:, None]
    r = np.sqrt(np.sum((xx[:, None, :] - xx[None, :, :]) ** 2, axis=-1))
    for _ in range(50):
        if not np.any(np.abs(r / (support * h) - 1.0) < 1e-6):
            break
        h *= 1.0 + 3.7e-4
    return h


def _cases(dim: int, support: float, variable_h: bool) -> list[_Case]:
    """The Table 1 patch and unsorted random particles (1-D), or random ones in 2-/3-D."""
    rng = np.random.default_rng(17)
    cases = []
    if dim == 1:
        x = np.concatenate([-0.6 + 0.001875 * np.arange(290, 320), 0.0075 * np.arange(1, 11)])
        h = _keep_off_the_boundary(x, 0.0155, support)
        cases.append(_Case(f"the Table 1 particles around x = 0 (spacing 0.001875 m left, 0.0075 m "
                           f"right), h = {h:g} m", x, np.full(x.size, h), support, h, True, 0.0))
        x = rng.uniform(0.0, 0.5, 80)
        h = _keep_off_the_boundary(x, 0.012, support)
        cases.append(_Case(f"80 unsorted particles at random in 0 < x < 0.5 m, h = {h:g} m", x,
                           np.full(x.size, h), support, h))
    else:
        x = rng.uniform(0.0, 1.0, (150, dim))
        h = _keep_off_the_boundary(x, 0.09 if dim == 2 else 0.15, support)
        cases.append(_Case(f"150 random particles in the unit {'square' if dim == 2 else 'cube'}, "
                           f"h = {h:g} m", x, np.full(150, h), support, h))
    if variable_h:
        base = cases[-1]
        hs = base.h * rng.uniform(0.6, 1.4, base.n)
        cases.append(_Case(f"{base.name.split(', h =')[0]}, each with its own h "
                           f"({hs.min():.3g} to {hs.max():.3g} m)", base.x, hs, support, hs.copy()))
    return cases


# --------------------------------------------------------------------------- reading the answer
def _read_pairs(out: Any, n: int) -> tuple[np.ndarray, np.ndarray, str]:
    """The answer as directed index arrays (i, j) and its form; ValueError if it is none of :data:`FORMS`."""
    if isinstance(out, np.ndarray) and out.ndim == 2 and out.shape == (n, n):
        if not (out.dtype == bool or np.all((out == 0) | (out == 1))):
            raise ValueError(f"an ({n}, {n}) matrix that is not boolean (values {np.unique(out)[:4]}...)")
        i, j = np.nonzero(out)
        return i, j, "matrix"
    if isinstance(out, np.ndarray) and out.ndim == 2 and out.shape[1] == 2:
        i, j, form = out[:, 0], out[:, 1], "index array"
    elif isinstance(out, (tuple, list)) and len(out) == 2 and n != 2:
        i, j, form = np.asarray(out[0]).reshape(-1), np.asarray(out[1]).reshape(-1), "pairs"
        if i.size != j.size:
            raise ValueError(f"the two index arrays have different lengths ({i.size} and {j.size})")
    elif isinstance(out, (tuple, list, np.ndarray)) and len(out) == n:
        lists = [np.asarray(nb).reshape(-1) for nb in out]
        i = np.concatenate([np.full(nb.size, k) for k, nb in enumerate(lists)])
        j = np.concatenate(lists) if lists else np.zeros(0)
        form = "lists"
    else:
        raise ValueError(f"a {type(out).__name__}{np.shape(out) if hasattr(out, '__len__') else ''}")
    for a in (i, j):
        if a.size and not (np.all(np.isfinite(a.astype(float))) and np.all(a == np.round(a))):
            raise ValueError("indices that are not integers")
        if a.size and (a.min() < 0 or a.max() >= n):
            raise ValueError(f"indices outside 0..{n - 1} (from {a.min()} to {a.max()})")
    return i.astype(np.int64), j.astype(np.int64), form


def _call(fn: Callable, rep: CheckReport, case: _Case) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The student's pairs for ``case`` (in 1-D x as shape (N,), else (N, 1)); None, reported, on failure."""
    tries = [case.x] if case.x.ndim == 2 else [case.x, case.x[:, None]]
    h_arg = case.h_arg.copy() if isinstance(case.h_arg, np.ndarray) else case.h_arg
    for k, x in enumerate(tries):
        try:
            with quiet():
                out = fn(x.copy(), h_arg)
        except Exception as exc:                          # noqa: BLE001 - student code
            if k + 1 < len(tries):
                continue
            call_error(rep, "your pair search", f"(x, h) on {case.name}", exc)
            return None
        if k == 1 and "x-column" not in rep.note_codes:
            rep.note("x-column", "your search failed on x of shape (N,) and was called with x of "
                     "shape (N, 1) (one column per dimension) - fine, the notebooks use both.")
        try:
            return _read_pairs(out, case.n)
        except (ValueError, TypeError) as exc:
            rep.problem("pairs-form", f"could not read the pairs your search returned on {case.name}: "
                        f"{exc}. Return {FORMS}.")
            return None
    return None


# --------------------------------------------------------------------------- the findings
@dataclass
class _Answer:
    """The student's pairs on one case, and what the course expects of them."""

    rep: CheckReport
    case: _Case
    i: np.ndarray
    j: np.ndarray
    form: str
    each: str                        # "once" or "both"
    want_self: bool
    found: set | None = None         # the pairs i < j, once the form is understood
    one_way: int = 0                 # "both": pairs listed in one direction only

    def problem(self, code: str, message: str) -> None:
        """Record a problem, once per code (the cases find the same mistake again)."""
        if code not in self.rep.codes:
            self.rep.problem(code, message)

    def passed(self, text: str) -> None:
        """Record what passed, once."""
        if text not in self.rep.passed:
            self.rep.passed.append(text)

    def where(self, pair: tuple) -> str:
        """A pair as the messages print it: the positions and r / h_ij."""
        i, j = pair
        xi, xj = np.round(self.case.x[i], 6), np.round(self.case.x[j], 6)
        return f"particles {i} and {j} (x = {xi} and {xj} m, r = {self.case.q()[i, j]:.3f} h_ij)"


def _self_pairs(a: _Answer) -> None:
    """The i = j pair included (the course leaves it out), or missing where it is wanted."""
    is_self = a.i == a.j
    n_self = np.unique(a.i[is_self]).size
    if a.want_self and n_self < a.case.n:
        a.problem("pairs-self-missing", f"you asked for the self-pairs (self_pairs=True: a mask you "
                  f"multiply with W for rho_i = sum_j m_j W_ij, Eqn. 2, where j = i is in the sum), "
                  f"but {a.case.n - n_self} of the {a.case.n} particles are not paired with "
                  "themselves on " + a.case.name + ". Did you fill the diagonal with False "
                  "(np.fill_diagonal)? Then the density sum loses m_i W(0, h).")
    elif a.want_self:
        a.passed("every particle paired with itself (self_pairs=True: the density sum includes j = i)")
    elif n_self:
        a.problem("pairs-self-included", f"your pairs include i = j (a particle with itself) for {n_self} "
                  f"of the {a.case.n} particles. The course's search leaves it out: the density adds "
                  "its self term m_i W(0, h) on its own, and in the forces the i = j term is zero - "
                  "or 0/0 where you divide by |x_i - x_j|. Leave out the diagonal, as the manual's "
                  "tip does with np.fill_diagonal (or take j > i). If you mean to include it, say "
                  "so: check_pairs(fn, self_pairs=True).")
    else:
        a.passed("no i = j self-pairs (the course's convention: the density adds m_i W(0, h) itself)")
    keep = ~is_self
    a.i, a.j = a.i[keep], a.j[keep]


def _duplicates(a: _Answer) -> None:
    """The same pair (i, j) listed more than once."""
    key, counts = np.unique(a.i * a.case.n + a.j, return_counts=True)
    if np.any(counts > 1):
        k = int(key[np.argmax(counts)])
        a.problem("pairs-duplicate", f"your answer lists the same pair more than once: (i, j) = "
                  f"({k // a.case.n}, {k % a.case.n}) appears {counts.max()} times ({np.sum(counts > 1)} "
                  "pairs in all). Each pair belongs in the list once, or a sum over the pairs "
                  "counts its contribution several times.")
    a.i, a.j = key // a.case.n, key % a.case.n


def _orientation(a: _Answer) -> None:
    """Each pair in both orders where the course lists it once, or once where both are needed."""
    ordered = set(zip(a.i.tolist(), a.j.tolist(), strict=True))
    a.found = {(min(p), max(p)) for p in ordered}
    both = sum(1 for (i, j) in a.found if (i, j) in ordered and (j, i) in ordered)
    if a.each == "once" and both:
        a.problem("pairs-twice", f"{'every' if both == len(a.found) else f'{both} of the'} pair"
                  f"{'' if both == len(a.found) else 's'} appear{'s' if both == len(a.found) else ''} "
                  "twice, as (i, j) and as (j, i). The course's pair arrays hold each pair once "
                  "(i < j: np.nonzero(np.triu(mask, k=1)), as in chapter 2), and a sum adds each "
                  "pair's term to both particles. If you mean both orders (full neighbour lists, "
                  "summed once), say so: check_pairs(fn, each_pair='both').")
    elif a.each == "both" and a.found and not both:
        a.problem("pairs-once", "each pair is listed for one of its two particles only (e.g. j > i): "
                  f"as {a.form}, particle i's entry must hold all its neighbours, those before it "
                  "as well as those after it, or the sums over a particle's neighbours miss half of "
                  "them. Keep the whole symmetric mask (no np.triu), or pass each_pair='once' if "
                  "you add every pair's term to both particles.")
    elif a.each == "both":
        a.one_way = len(a.found) - both
    if not a.rep.codes & {"pairs-twice", "pairs-once"}:
        a.passed(f"your answer read as {a.form}, each pair "
                 f"{'once' if a.each == 'once' else 'in both orders'}")


def _h_not_averaged(a: _Answer, ref: set) -> bool:
    """The radius from one particle's h (h_i, h_j, the larger or the smaller) instead of h_ij (Eqn. 7)."""
    if np.ptp(a.case.h) == 0 or not (a.case.within("min") <= a.found <= a.case.within("max")):
        return False
    a.problem("pairs-h-not-averaged", f"with a smoothing length per particle your search does not use "
              f"h_ij = (h_i + h_j)/2 (Eqn. 7): on {a.case.name} it finds {len(a.found)} pairs, "
              f"r <= {a.case.support:g} h_ij gives {len(ref)}. It looks like the radius "
              f"{a.case.support:g} h_i of one particle (or the larger/smaller h); then i may see j "
              "while j does not see i, and the pair forces are not equal and opposite. Compare "
              f"r_ij with {a.case.support:g} * 0.5 * (h[:, None] + h[None, :]).")
    return True


def _radius(a: _Answer, ref: set) -> bool:
    """A clean cut at another radius: the support h instead of 2 h, or some other number."""
    q = a.case.q()
    iu, ju = np.triu_indices(a.case.n, k=1)
    inside = np.array([(i, j) in a.found for i, j in zip(iu.tolist(), ju.tolist(), strict=True)])
    qin, qout = q[iu, ju][inside], q[iu, ju][~inside]
    if not inside.any():
        a.problem("pairs-none", f"your search found no pairs on {a.case.name}; there are {len(ref)} "
                  f"with r <= {a.case.support:g} h_ij.")
        return True
    if qout.size and qin.max() >= qout.min():
        return False
    lo, hi = qin.max(), (qout.min() if qout.size else np.inf)
    if lo < 1.0 < hi or np.isclose(lo, 1.0) or np.isclose(hi, 1.0):
        a.problem("pairs-support-h", f"your search keeps the pairs with r <= h, but the cubic spline "
                  f"reaches {a.case.support:g} h (W = 0 only for q = r/h >= {a.case.support:g}): the "
                  f"search radius is R = {a.case.support:g} h. On {a.case.name} you find {len(a.found)} "
                  f"pairs, {len(ref)} are within {a.case.support:g} h.")
    else:
        between = f"between {lo:.3g} h and {hi:.3g} h" if np.isfinite(hi) else f"of at least {lo:.3g} h"
        a.problem("pairs-radius", f"your search keeps the pairs up to a radius {between}; the cubic "
                  f"spline's support is {a.case.support:g} h, so R = {a.case.support:g} h "
                  f"({len(a.found)} pairs found, {len(ref)} within "
                  f"{a.case.support:g} h on {a.case.name}). Compare the squared distance with R**2, "
                  "or the distance with R.")
    return True


def _index_window(a: _Answer, ref: set) -> bool:
    """Neighbours taken by index (the K next particles each side), as if the spacing were uniform."""
    if not a.case.sorted_1d:
        return False
    k = max(j - i for i, j in a.found)
    window = {(i, j) for i in range(a.case.n) for j in range(i + 1, min(i + k + 1, a.case.n))}
    if a.found != window:
        return False
    a.problem("pairs-index-window", f"your search takes the {k} next particles on each side (by index), "
              "as if the spacing were uniform. In Table 1 it changes at x = 0 from 0.001875 m to "
              f"0.0075 m, so {len(ref - a.found)} pairs within {a.case.support:g} h are missed and "
              f"{len(a.found - ref)} pairs beyond it taken on {a.case.name}. Decide by the distance, "
              f"|x_i - x_j| <= {a.case.support:g} h.")
    return True


def _across_spacing(a: _Answer, ref: set) -> bool:
    """Pairs missing only across x = 0, where the spacing changes (left and right searched apart)."""
    x0, missing = a.case.interface, ref - a.found
    if x0 is None or not missing or a.found - ref:
        return False
    x = a.case.x
    if not all((x[i] <= x0 < x[j]) or (x[j] <= x0 < x[i]) for i, j in missing):
        return False
    a.problem("pairs-missing-across-spacing", f"all {len(missing)} missing pairs have one particle on "
              f"each side of x = {x0:g}, where the spacing changes from 0.001875 m to 0.0075 m, e.g. "
              f"{a.where(min(missing))}. Do you search the left and right states separately, or use "
              "one spacing to decide who is near? Search all particles together, by the distance.")
    return True


def _missing_or_extra(a: _Answer, ref: set) -> None:
    """No recognised pattern: the pairs missing and those beyond the support, with an example each."""
    q = a.case.q()
    missing, extra = ref - a.found, a.found - ref
    if missing:
        p = min(missing, key=lambda ij: q[ij])
        a.problem("pairs-missing", f"{len(missing)} of the {len(ref)} pairs within {a.case.support:g} "
                  f"h_ij are missing on {a.case.name}, e.g. {a.where(p)}.")
    if extra:
        p = max(extra, key=lambda ij: q[ij])
        a.problem("pairs-extra", f"{len(extra)} pairs farther apart than {a.case.support:g} h_ij are "
                  f"in your answer on {a.case.name}, e.g. {a.where(p)}.")


def _compare(a: _Answer) -> None:
    """The pairs found against r_ij <= support h_ij: passed, or the first recognised mistake."""
    ref = a.case.within()
    if a.found == ref:
        a.passed(f"all {len(ref)} pairs with r <= {a.case.support:g} h_ij found, none beyond, "
                 f"on {a.case.name}")
        if a.one_way:
            a.problem("pairs-asymmetric", f"{a.one_way} pairs are listed for one particle only on "
                      f"{a.case.name}: j is i's neighbour but i not j's. A pair is a pair for both.")
        return
    for recognise in (_h_not_averaged, _radius, _index_window, _across_spacing):
        if recognise(a, ref):
            return
    _missing_or_extra(a, ref)


# --------------------------------------------------------------------------- the check
def check_pairs(pairs: Callable[..., Any], dim: int = 1, self_pairs: bool = False,
                each_pair: str | None = None, variable_h: bool = False,
                support: float = 2.0) -> CheckReport:
    r"""Check a student's pair search ``pairs(x, h)`` against the distances.

    Parameters
    ----------
    pairs : callable
        ``pairs(x, h)``: positions ``x`` (1-D: shape (N,), or (N, 1) if your function wants a
        column; d-D: (N, d)) and the smoothing length ``h`` (a float; with ``variable_h`` an
        array, one per particle). Returns the pairs with
        :math:`|\mathbf{x}_i - \mathbf{x}_j| \le` ``support`` :math:`h_{ij}`, with
        :math:`h_{ij} = (h_i + h_j)/2` (Eqn. 7), as one of :data:`FORMS`.
    dim : {1, 2, 3}
        1: the Table 1 particles around x = 0 and unsorted random ones; 2, 3: random particles.
    self_pairs : bool
        False (the course's convention): no pair (i, i). True: every particle paired with itself,
        for a mask you multiply with W in the density sum (Eqn. 2).
    each_pair : {None, "once", "both"}
        How often a pair appears: None takes "once" for index arrays and "both" for a matrix or
        neighbour lists.
    variable_h : bool
        Also test with a smoothing length per particle (then ``h`` is an array).
    support : float
        The kernel's support in units of h (2 for the cubic spline).

    Returns
    -------
    CheckReport
        Recognised mistakes (codes): ``pairs-self-included``, ``pairs-self-missing``,
        ``pairs-duplicate``, ``pairs-twice``, ``pairs-once``, ``pairs-asymmetric``,
        ``pairs-support-h``, ``pairs-radius``, ``pairs-none``, ``pairs-h-not-averaged``,
        ``pairs-index-window``, ``pairs-missing-across-spacing``, ``pairs-missing``,
        ``pairs-extra``, ``pairs-form``, ``call-error``.
    """
    need_callable(pairs, "check_pairs", "pairs(x, h)")
    check_dim(dim)
    if each_pair not in (None, "once", "both"):
        raise ValueError(f"each_pair must be None, 'once' or 'both', got {each_pair!r}")
    rep = CheckReport("your pair search", called_as=f"pairs(x, h) in {dim}-D, radius {support:g} h_ij")
    for case in _cases(dim, float(support), variable_h):
        got = _call(pairs, rep, case)
        if got is None:
            break
        i, j, form = got
        each = each_pair or ("once" if form in ("pairs", "index array") else "both")
        a = _Answer(rep, case, i, j, form, each, self_pairs)
        for finding in (_self_pairs, _duplicates, _orientation):
            finding(a)
        _compare(a)
    return rep
