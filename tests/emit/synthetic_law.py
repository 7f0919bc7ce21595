"""A small synthetic law with the C interface's signature, built from the model's mixer plus sin,
cos, asin, sqrt, fmin/fmax, if_else and division: the emitter tests' input where a real law would
tie them to its tuning (the golden files change only with the templates and the back ends, not
when a law's gains or equations change)."""
from __future__ import annotations

import casadi as ca

from quadgen.codegen import model
from quadgen.codegen.laws.cascade import NM


def synthetic_functions(config):
    p = config.quad
    x, r, m, a = ca.SX.sym("x", 12), ca.SX.sym("r", 12), ca.SX.sym("m", NM), ca.SX.sym("a", 4)
    dt = 1.0 / config.controller["ctrl_rate"]
    tilt = config.controller["max_tilt_deg"] * ca.pi / 180

    def attitude(phi_d, theta_d, psi_d, U1, mem):
        e = ca.vertcat(phi_d - x[6], theta_d - x[7], psi_d - x[8])
        cos_t = ca.fmax(ca.cos(x[6]) * ca.cos(x[7]), config.controller["min_cos_tilt"])
        wr = ca.sqrt(mem[6:10])  # the rotor commands of the last step
        om = wr[0] - wr[1] + wr[2] - wr[3]
        U = ca.vertcat(U1 / cos_t, 0.05 * e[0] - 0.01 * x[9] + 1e-4 * om * x[10], 0.05 * e[1] - 0.01 * x[10],
                       0.02 * e[2] - 0.005 * x[11])
        ints = ca.fmin(ca.fmax(mem[3:6] + dt * e, -2.0), 2.0)
        w2 = model.mixer(U, p, config.frame)
        return ca.vertcat(U, phi_d, theta_d, w2), ca.vertcat(mem[0:3], ints, w2)

    ex, ey, ez = r[0] - x[0], r[1] - x[1], r[2] - x[2]
    U1 = p["m"] * (p["g"] + 2.0 * ez - 1.5 * x[5] + r[10])
    ux, uy = 0.5 * ex - 0.8 * x[3] + r[8], 0.5 * ey - 0.8 * x[4] + r[9]
    s = ca.sin(r[3]) / (1.0 + ca.fabs(ux)) + ca.cos(r[3]) * 0.01
    phi_d = ca.asin(ca.fmin(ca.fmax(ux * s - uy / (p["g"] + 1.0), -ca.sin(tilt)), ca.sin(tilt)))
    theta_d = ca.if_else(ux > 0, ca.fmin(ux / p["g"], tilt), ca.fmax(ux / p["g"], -tilt))
    u, mn = attitude(phi_d, theta_d, r[3], U1, m)
    mn[0:3] = m[0:3] + dt * ca.vertcat(ex, ey, ez)
    step = ca.Function("fake_step", [x, r, m], [u, mn])
    ua, mna = attitude(a[0], a[1], a[2], a[3], m)
    att = ca.Function("fake_attitude_step", [x, a, m], [ua, mna])
    return step, att


def synthetic_law(config, name="smc"):
    """A quadgen.codegen.laws.Law around synthetic_functions."""
    from quadgen.codegen.laws import Law

    step, att = synthetic_functions(config)
    return Law(name=name, config=config, ctrl_rate=config.controller["ctrl_rate"], step=step, attitude_step=att,
               channel_gains={"z": (1.0, 2.0, 0.5), "xy": (0.5, 0.8, 0.1)})
