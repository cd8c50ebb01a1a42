"""P1 assembly (mech/fem.py) against scikit-fem's own forms, and rigid motions."""

import numpy as np
from skfem import Basis, BilinearForm, ElementTriP1, ElementVector, MeshTri
from skfem.helpers import ddot, sym_grad, trace

from llpmodel.mech.fem import P1Body
from llpmodel.mech.material import Elastic, neo_hookean


def test_small_strain_stiffness_equals_scikit_fem_linear_elasticity(coarse_mesh) -> None:
    m = coarse_mesh
    body = P1Body(m.points, m.triangles)
    mat = Elastic(E=10.0, nu=0.3)
    F = np.broadcast_to(np.eye(2), (m.n_triangles, 2, 2)).copy()
    K = body.stiffness(neo_hookean(F, mat)[1])

    mesh = MeshTri(m.points.T.copy(), m.triangles.T.copy())
    basis = Basis(mesh, ElementVector(ElementTriP1()), intorder=1)

    @BilinearForm
    def elasticity(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return mat.lam * trace(eu) * trace(ev) + 2 * mat.mu * ddot(eu, ev)

    Ks = elasticity.assemble(basis)
    # map scikit-fem's DOF numbering onto ours (2 * node + component)
    perm = np.empty(body.n_dofs, dtype=np.int64)
    perm[basis.nodal_dofs[0]] = 2 * np.arange(m.points.shape[0])
    perm[basis.nodal_dofs[1]] = 2 * np.arange(m.points.shape[0]) + 1
    Ks = Ks.tocoo()
    ours = K.tocoo()
    ref = {(perm[i], perm[j]): v for i, j, v in zip(Ks.row, Ks.col, Ks.data)}
    diff = max(abs(v - ref.get((i, j), 0.0)) for i, j, v in zip(ours.row, ours.col, ours.data))
    assert diff < 1e-10 * abs(ours.data).max()
    assert ours.nnz == Ks.nnz


def test_rigid_motion_gives_no_force(coarse_mesh) -> None:
    m = coarse_mesh
    body = P1Body(m.points, m.triangles)
    th = 0.4
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    u = (m.points @ R.T - m.points + [3.0, -2.0]).ravel()
    F = body.deformation_gradient(u)
    assert np.allclose(F, R, atol=1e-12)
    P, _, _ = neo_hookean(F, Elastic(E=10.0, nu=0.3))
    # a 1 % strain would give nodal forces of order 0.01 E h² / h ~ 0.4 nN here
    assert np.abs(body.internal_force(P)).max() < 1e-9


def test_tangent_is_the_derivative_of_the_internal_force(coarse_mesh) -> None:
    m = coarse_mesh
    body = P1Body(m.points, m.triangles)
    mat = Elastic(E=10.0, nu=0.3)
    rng = np.random.default_rng(0)
    u = 1e-3 * rng.standard_normal(body.n_dofs)   # slivers invert beyond ~1e-2
    du = rng.standard_normal(body.n_dofs)
    P, A, _ = neo_hookean(body.deformation_gradient(u), mat)
    h = 1e-6
    fp = body.internal_force(neo_hookean(body.deformation_gradient(u + h * du), mat)[0])
    fm = body.internal_force(neo_hookean(body.deformation_gradient(u - h * du), mat)[0])
    assert np.allclose((fp - fm) / (2 * h), body.stiffness(A) @ du, rtol=1e-6, atol=1e-8)


def test_small_strain_manufactured_solution_converges_at_second_order(layout) -> None:
    """u* = eps (sin px cos qy, cos px sin qy); body force -div sigma(u*), u = u* on the boundary.

    Linear elasticity is the small-strain limit of the neo-Hookean tangent at F = I.
    """
    import scipy.sparse.linalg as spla

    from llpmodel.coupling.llp.mesh import llp_mesh

    mat = Elastic(E=10.0, nu=0.3)
    p, q = np.pi / 60.0, np.pi / 25.0
    hs, errors = [], []
    for h in (6.0, 4.0, 3.0, 2.0):
        m = llp_mesh(layout, h, resolve_cells=False)
        body = P1Body(m.points, m.triangles)
        F = np.broadcast_to(np.eye(2), (m.n_triangles, 2, 2)).copy()
        K = body.stiffness(neo_hookean(F, mat)[1]).tocsr()
        x, y = m.points.T
        exact = np.column_stack([np.sin(p * x) * np.cos(q * y), np.cos(p * x) * np.sin(q * y)])
        grad_div = (p + q) * np.column_stack([-p * np.sin(p * x) * np.cos(q * y),
                                              -q * np.cos(p * x) * np.sin(q * y)])
        force = -((mat.lam + mat.mu) * grad_div - mat.mu * (p * p + q * q) * exact)
        load = body.lumped_area(np.ones(m.n_triangles)) * force.ravel()
        edges = np.sort(np.concatenate([m.triangles[:, [0, 1]], m.triangles[:, [1, 2]],
                                        m.triangles[:, [2, 0]]]), axis=1)
        uniq, count = np.unique(edges, axis=0, return_counts=True)
        boundary = np.unique(uniq[count == 1])
        fixed = np.concatenate([2 * boundary, 2 * boundary + 1])
        free = np.setdiff1d(np.arange(body.n_dofs), fixed)
        u = np.zeros(body.n_dofs)
        u[fixed] = exact.ravel()[fixed]
        rhs = load[free] - K[free][:, fixed] @ u[fixed]
        u[free] = spla.spsolve(K[free][:, free].tocsc(), rhs)
        # error of the P1 field at the triangle centroids
        centroid = m.centroids
        exact_c = np.column_stack([np.sin(p * centroid[:, 0]) * np.cos(q * centroid[:, 1]),
                                   np.cos(p * centroid[:, 0]) * np.sin(q * centroid[:, 1])])
        err = u.reshape(-1, 2)[m.triangles].mean(axis=1) - exact_c
        hs.append(np.sqrt(m.areas.mean()))
        errors.append(np.sqrt(np.dot(m.areas, (err ** 2).sum(axis=1)) / m.areas.sum()))
    order = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    print(f"P1 small-strain MMS: h {np.round(hs, 3)} L2 {errors} order {order:.2f}")
    assert 1.7 < order < 2.4, (hs, errors, order)


def test_a_degenerate_or_clockwise_triangle_is_refused() -> None:
    import pytest

    points = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    for tri in ([0, 1, 2], [0, 3, 1]):             # area exactly 0; clockwise
        with pytest.raises(ValueError, match="counter-clockwise and non-degenerate"):
            P1Body(points, np.array([tri]))
