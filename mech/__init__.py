"""Finite-strain mechanics of the LLP (Sec. 2.3, Appendix "Constitutive Model").

Knows nothing of chemistry: takes a mesh, labels and per-cell active strains.
So far: the constitutive laws, vectorised over quadrature points.
"""
