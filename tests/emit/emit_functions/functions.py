"""Three CasADi Functions that are not laws, for `quadgen emit` (tests/emit/test_emit_any.py)."""
import casadi as ca
import numpy as np


def lqr_saturated():
    """u = sat(-K x, +-u_max) of a 2x2 LQR (a double integrator per axis, python-control's lqr)."""
    import control
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    K, _, _ = control.lqr(A, np.array([[0.0], [1.0]]), np.diag([10.0, 1.0]), np.array([[1.0]]))
    Kfull = np.kron(np.eye(2), K)            # two axes: x = [p1, v1, p2, v2]
    x = ca.SX.sym("x", 4)
    u = -ca.mtimes(ca.DM(Kfull), x)
    return ca.Function("lqr", [x], [ca.fmin(ca.fmax(u, -2.0), 2.0)], ["x"], ["u"])


def rotation():
    """R(phi, theta, psi), Z-Y-X Euler angles, body to inertial (row-major 9 elements)."""
    from quadgen.codegen.model import rotation_body_to_inertial
    e = ca.SX.sym("euler", 3)
    R = rotation_body_to_inertial(e[0], e[1], e[2])
    return ca.Function("rot", [e], [ca.reshape(R.T, 9, 1)], ["euler"], ["R"])


def rational():
    """p(x, y) / (1 + x^2 + y^2): a polynomial with a division."""
    a = ca.SX.sym("a", 2)
    x, y = a[0], a[1]
    p = 0.5 * x ** 3 - 2.0 * x * y + 3.0 * y ** 2 - 1.0
    return ca.Function("poly", [a], [p / (1.0 + x * x + y * y)], ["a"], ["q"])
