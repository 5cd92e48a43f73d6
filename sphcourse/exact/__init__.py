"""Reference solutions the tests and the book compare SPH against.

:mod:`~sphcourse.exact.riemann`
    The exact solution of the 1-D Riemann problem (the Sod shock tube, Project 1).
:mod:`~sphcourse.exact.sound_wave`
    The linear solution of a small sound pulse in a uniform gas (the smooth-flow
    reference of chapter 08), and the size of the second-order term it neglects.
:mod:`~sphcourse.exact.sedov`
    The Sedov-Taylor similarity solution of a point explosion.
:mod:`~sphcourse.exact.polytrope`
    The hydrostatic n = 1 polytrope (the planets of Project 2).
:mod:`~sphcourse.exact.rotation`
    Eqn. (13): the angular momentum of a uniform spinning sphere, the manual's Figure 5.

Imports: :mod:`sphcourse.constants` only (plain numpy and scipy); nothing of the
solver, so a reference can never share a bug with what it checks.
"""
