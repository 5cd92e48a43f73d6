r"""Checks students can run on their own code: the kernel, its gradient, the viscosity, the density.

Where it lives: :mod:`~sphcourse.course.checks.kernels` (``check_kernel``),
:mod:`~sphcourse.course.checks.gradients` (``check_kernel_gradient``),
:mod:`~sphcourse.course.checks.viscosity` (``check_viscosity``),
:mod:`~sphcourse.course.checks.density` (``check_density``); ``_common`` holds what they
share (the report, calling student code, the normalisation integral and the explanation
of a wrong constant). Each module has one small function per mistake it recognises and a
short ``check_*`` that runs them. Import from this package, not from its modules.

Each ``check_*`` function takes *your* function, calls it on test values, compares
the answers with the manual's formulas and returns a :class:`CheckReport`: a
verdict (``report.ok``), one plain-language message per problem found, and notes.
In a notebook, the report shows itself::

    from sphcourse.course.checks import check_kernel, check_kernel_gradient
    check_kernel(W_cubic)                        # last line of a cell: the verdict is shown
    print(check_kernel_gradient(dWdr_cubic, W=W_cubic))

A wrong answer never raises: it is reported. Only input that is not a function
raises ``TypeError``.

Calling conventions
-------------------
The checks call your functions the way the notebooks write them:

``check_kernel(W, dim=1)``
    ``W(r, h, dim)`` (a third parameter named ``dim``/``ndim``/``d`` is passed by
    keyword), or ``W(r, h)`` if your kernel takes two arguments, or ``W(r)`` if ``h`` is
    fixed inside it (then pass that ``h``: ``check_kernel(W, h=0.015)``). ``r`` is a
    numpy array of distances >= 0; a function that only takes single numbers works too.
``check_kernel_gradient(dW, W=None, dim=1)``
    The radial derivative ``dW(r, h[, dim])`` = dW/dr, as ``dWdr_cubic`` in chapter 1
    (``form="radial"``), or the gradient itself (``form="gradient"``):
    ``gradW(x_ij, h[, dim])`` = :math:`\nabla_i W_{ij}`, with ``x_ij`` the signed
    separations x_i - x_j (1-D: shape (n,); d-D: shape (n, d)). In 1-D the default
    ``form="auto"`` tells the two apart (the gradient is odd in x_ij). With ``W`` given,
    the derivative is compared with the numerical derivative of *your* W; without, with the
    cubic spline's.
``check_viscosity(Pi, dim=1)``
    ``Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)`` with the pair averages of Eqns. 5-7, or
    ``Pi(x_ij, v_ij, h_i, h_j, c_i, c_j, rho_i, rho_j)`` (your function averages), returning
    :math:`\Pi_{ij}` of Eqn. 3 for arrays of pairs (1-D: ``x_ij``, ``v_ij`` of shape (n,);
    d-D: (n, d)), with the manual's alpha = beta = 1 and varphi = 0.1 h_ij unless you
    pass others. Wrap a function with another signature:
    ``check_viscosity(lambda x, v, h, c, rho: my_pi(v, x, h, rho, c))``.
``check_density(density)``
    ``density(x, m, h)`` for the Table 1 particles (x: shape (400,), m: shape (400,),
    h = 0.015 m) returning :math:`\rho_i = \sum_j m_j W(|x_i - x_j|, h)` (Eqn. 2).

Where to use them: chapter 1 (``W_cubic``, ``dWdr_cubic`` and the Wendland exercise),
chapter 4 (the viscosity term and the density of ``derivatives``), or any Project 1 or 2
code of your own.

The steps of the two projects have checks of their own (the calling conventions are in
each function's docstring):

Project 1
    ``check_pairs(pairs)`` — the pair search by broadcasting, ``pairs(x, h)``;
    ``check_eos(eos)`` — ``eos(rho, e, gamma) -> (p, c)``, either sound speed of Eqn. 9;
    ``check_forces(forces)`` — Eqn. 2 with Pi = 0, ``forces(x, v, m, h, rho, p) -> (dvdt, dedt)``;
    ``check_integrator_step(step)`` — ``step(x, v, e, dt, derivs) -> (x, v, e)``, Euler or leapfrog;
    ``check_l1_error(l1_error)`` — ``l1_error(q, q_exact)``, the mean absolute error of chapter 7.
Project 2
    ``check_density_3d``, ``check_forces_3d``, ``check_lattice_3d`` — the same on a 3-D lattice;
    ``check_gravity(gravity)`` — Eqns. 11-12, ``gravity(x, m, h) -> acc`` or ``(acc, phi)``;
    ``check_planet_io(read, write)`` — Planet files in the manual's format;
    ``check_relaxation(damping, stop)`` — the damping term and the stopping rule;
    ``check_collision_setup(setup)`` — centre-of-mass frame, mutual escape speed, impact
    parameter, spin; ``check_angular_momentum(L)`` — Eqn. 13 and the Fig. 5 table;
    ``check_bound_mass(bound_mass)`` — the bound mass by the iterative energy criterion.

:mod:`sphcourse.course.steps` lists the steps with their checks and the library's versions,
and :func:`~sphcourse.course.steps.use_yours` is how a chapter picks yours or the library's.
"""
from sphcourse.course.checks._common import SURFACE, CheckReport, Finding
from sphcourse.course.checks.collision import check_angular_momentum, check_collision_setup
from sphcourse.course.checks.density import check_density
from sphcourse.course.checks.eos import check_eos
from sphcourse.course.checks.forces import check_forces
from sphcourse.course.checks.gradients import check_kernel_gradient
from sphcourse.course.checks.gravity import check_gravity
from sphcourse.course.checks.integrator import check_integrator_step
from sphcourse.course.checks.kernels import check_kernel
from sphcourse.course.checks.l1 import check_l1_error
from sphcourse.course.checks.lattice3d import check_density_3d, check_forces_3d, check_lattice_3d
from sphcourse.course.checks.outcome import check_bound_mass
from sphcourse.course.checks.pairs import check_pairs
from sphcourse.course.checks.planet_io import check_planet_io
from sphcourse.course.checks.relaxation import check_relaxation
from sphcourse.course.checks.viscosity import check_viscosity

__all__ = ["CheckReport", "Finding", "check_kernel", "check_kernel_gradient", "check_viscosity",
           "check_density", "SURFACE",
           "check_pairs", "check_eos", "check_forces", "check_integrator_step", "check_density_3d",
           "check_forces_3d", "check_lattice_3d", "check_gravity", "check_planet_io", "check_relaxation",
           "check_collision_setup", "check_angular_momentum", "check_l1_error", "check_bound_mass"]
