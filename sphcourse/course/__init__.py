"""Course tools: what the chapters, the report kit and the instructors use.

:mod:`~sphcourse.course.checks`
    Explaining the common mistakes in a student's own kernel, gradient, viscosity and
    density functions.
:mod:`~sphcourse.course.analysis`
    Comparing a run with its reference: L1 errors, oscillations, planet measures.
:mod:`~sphcourse.course.study`
    Accuracy-against-cost sweeps with a disk cache.
:mod:`~sphcourse.course.smooth_study`
    Where SPH converges: the sound wave's order against N and against wall time.
:mod:`~sphcourse.course.outcome`
    What a collision leaves: the bound remnant, the disk, escaping mass, spin and shape.
:mod:`~sphcourse.course.hard_cases`
    The stress suite: hard runs and the numbers measured on them.
:mod:`~sphcourse.course.plotting`, :mod:`~sphcourse.course.render`
    Profiles, column density and slice images, animations.
:mod:`~sphcourse.course.figures`, :mod:`~sphcourse.course.own_figures`
    The report figures of both projects, with their provenance: from the course's
    reference runs, or from the student's saved runs.
:mod:`~sphcourse.course.run_folder`
    Run folders: a finished run on disk (``run --output DIR``, :func:`~sphcourse.course.run_folder.save_run`)
    and read back, with whose code its effects were.
:mod:`~sphcourse.course.student`
    Student versions of the notebooks (solutions removed).
:mod:`~sphcourse.course.refresh_outputs`
    Storing the text outputs that nbval compares (``python -m sphcourse refresh-outputs``).

Imports: every lower package (:mod:`sphcourse.solver`, :mod:`sphcourse.exact`,
:mod:`sphcourse.io`, :mod:`sphcourse.scenes`); nothing imports this package except
the command line.
"""
