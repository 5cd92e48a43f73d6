"""The solver's errors and the "did you mean" hint, in a module that imports nothing heavy.

The command line, the scene registry and the error handling import these without
loading numpy or numba (``python -m sphcourse list`` needs neither);
:mod:`sphcourse.solver.engine` re-exports every class, so ``engine.SceneError`` is
this one.
"""
from __future__ import annotations

from collections.abc import Iterable

__all__ = ["SceneError", "CheckpointError", "CheckpointWarning", "SimulationUnstable", "did_you_mean"]


def did_you_mean(name: object, choices: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the choice spelt closest to ``name``, or ``""``.

    The comparison (difflib, cutoff 0.6) ignores case, so ``Sod-Lab`` finds ``sod-lab``.

    Parameters
    ----------
    name : object
        The unknown name that was given (anything else than a string is compared as
        its ``str``).
    choices : iterable of str
        The known names.

    Returns
    -------
    str
        The suggestion, to append to an error message.
    """
    import difflib

    lowered = {str(c).lower(): str(c) for c in choices}
    close = difflib.get_close_matches(str(name).lower(), list(lowered), n=1, cutoff=0.6)
    return f"; did you mean {lowered[close[0]]!r}?" if close else ""


class SceneError(ValueError):
    """A scene that cannot run: missing fields, bad parameters, unknown names."""


class CheckpointError(SceneError):
    """A checkpoint file that cannot be read: empty, truncated, corrupt or not a checkpoint."""


class CheckpointWarning(UserWarning):
    """An unreadable checkpoint was skipped (:func:`~sphcourse.solver.engine.latest_checkpoint`)."""


class SimulationUnstable(RuntimeError):
    """A run produced a non-physical state; raised at the first bad step.

    Attributes
    ----------
    step, t : int, float
        The step that went bad and the time it would have reached.
    quantity : str
        The offending field (NaN/inf, rho <= 0, e < 0), or what a bound of the time
        control measures: ``"E_total"`` (``max_energy_step``, ``max_energy_total``),
        ``"x"`` (``max_extent``), ``"dt"`` (a collapsed adaptive step).
    problem : str
        What is wrong with it; for a bound, its name and value and the measured change.
    particles : list of int
        Indices of (up to 10 of) the offending particles (for the energy bounds: those
        whose energy changed most in the step).
    last_good : dict
        Copy of the state before the bad step.
    cause : str
        The most likely cause, with a suggestion.
    """

    def __init__(self, step, t, quantity, particles, problem, cause, last_good):
        self.step, self.t, self.quantity, self.problem = step, t, quantity, problem
        self.particles, self.cause, self.last_good = list(particles), cause, last_good
        shown = ", ".join(map(str, self.particles[:10]))
        super().__init__(f"simulation unstable at step {step} (t = {t:.6g}): {quantity} {problem} "
                         f"for particle(s) {shown}. Likely cause: {cause}")
