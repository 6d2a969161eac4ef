# Copyright (C) 2026 fsi_dlm developers
#
# This file is part of fsi_dlm
#
# SPDX-License-Identifier:    MIT
"""Resources that outlive their solver: UFL's dispatch caches (see fsi_dlm.petsc_garbage)."""

import gc
import weakref

import basix.ufl
import ufl
from fsi_dlm.petsc_garbage import clear_dispatch_caches


def _derived_form_domain() -> weakref.ref:
    """Differentiate a form (as a neo-Hookean tangent does); a weak reference to its domain."""
    domain = ufl.Mesh(basix.ufl.element("Lagrange", "quadrilateral", 1, shape=(2,)))
    V = ufl.FunctionSpace(domain, basix.ufl.element("Lagrange", "quadrilateral", 2, shape=(2,)))
    u = ufl.Coefficient(V)
    F = ufl.inner(ufl.grad(u), ufl.grad(u)) ** 2 * ufl.dx
    ufl.algorithms.expand_derivatives(ufl.derivative(F, u))
    return weakref.ref(domain)


def test_derived_forms_do_not_keep_their_domain_alive():
    """After the caches are emptied, nothing keeps a differentiated form's domain (and so a
    dolfinx mesh and its communicators) alive; on Python 3.13.0 it stays alive without."""
    domain = _derived_form_domain()
    clear_dispatch_caches()
    gc.collect()
    assert domain() is None
