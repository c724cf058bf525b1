"""An outside referee for grapple's physically consistent LS (docs/design.md section 14,
"Physically consistent LS"): the same semidefinite program solved by CVXPY with the
Clarabel interior-point solver.

usage: python tests/interop/sdp_referee.py CASES.json

Each case holds the accumulated normal equations `N` (10 x 10) and `r` of one-step
parameters `theta = [1/m, a_x, a_y, a_z, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`, the LS estimate and
grapple's `ls-physical` estimate. The referee solves

    minimise  theta^T N theta - 2 r^T theta
    subject to Sigma(I) = tr(I)/2 * 1 - I  positive semi-definite,
               [1/m, a] = [1/m, a]_LS   (the cases have a positive LS mass)

and prints, per case, the referee's estimate, both estimates' cost in excess of LS's
(`cost_ls` is 0), how far grapple moved the held parameters and the least eigenvalue of
each estimate's Sigma, as one JSON list on stdout.
"""
import json
import sys

import cvxpy as cp
import numpy as np

HELD = 4


def inertia(x):
    """The symmetric inertia matrix of I# = [Ixx, Ixy, Ixz, Iyy, Iyz, Izz] (a CVXPY
    expression or a NumPy vector)."""
    return [[x[0], x[1], x[2]], [x[1], x[3], x[4]], [x[2], x[4], x[5]]]


def second_moment(i):
    """Sigma = tr(I)/2 * 1 - I of a NumPy inertia matrix."""
    return 0.5 * np.trace(i) * np.eye(3) - i


def solve(n, ls):
    """The referee's minimum over the inertia, the mass and centroid held at LS's. With
    them held, `f(theta) - f(theta_LS) = dI^T N_II dI` (`dI = I# - I#_LS`, the gradient
    is zero at LS), solved as a sum of squares in a Cholesky factor of `N_II` scaled to a
    unit norm, so that the solver sees a well-conditioned problem."""
    n_ii = n[HELD:, HELD:]
    scale = np.linalg.norm(n_ii, 2)
    factor = np.linalg.cholesky(n_ii / scale).T
    x = cp.Variable(6)
    i = cp.bmat(inertia(x))
    sigma = 0.5 * cp.trace(i) * np.eye(3) - i
    problem = cp.Problem(
        cp.Minimize(cp.sum_squares(factor @ (x - ls[HELD:]))),
        [0.5 * (sigma + sigma.T) >> 0],
    )
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    return np.concatenate([ls[:HELD], x.value]), problem.status


def main():
    cases = json.load(open(sys.argv[1]))
    out = []
    for c in cases:
        n = np.array(c["n"])
        ls = np.array(c["ls"])
        grapple = np.array(c["grapple"])
        if ls[0] <= 0:
            raise SystemExit("a case with a non-positive LS mass: only held cases are refereed")
        ref, status = solve(n, ls)

        def f(t):
            """The cost's excess over LS, exactly dI^T N_II dI with the mass and
            centroid held (both estimates hold them; checked in the output)."""
            d = t - ls
            return float(d @ n @ d)

        out.append(
            {
                "status": status,
                "referee": ref.tolist(),
                "cost_referee": f(ref),
                "cost_grapple": f(grapple),
                "cost_ls": 0.0,
                "held_moved": float(np.abs(grapple[:HELD] - ls[:HELD]).max()),
                "min_eig_grapple": float(
                    np.linalg.eigvalsh(second_moment(np.array(inertia(grapple[HELD:])))).min()
                ),
                "min_eig_referee": float(
                    np.linalg.eigvalsh(second_moment(np.array(inertia(ref[HELD:])))).min()
                ),
            }
        )
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
