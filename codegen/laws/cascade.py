"""The control cascade shared by every channel design (the chapter's three laws, a user's):
position -> attitude references, altitude -> U1, attitude -> U2..U4, then the mixer. Each
channel's virtual acceleration nu comes from the law's ChannelDesign; everything else is the
model inverted.

The model inversions are derived from codegen.model, not written here: each attitude/altitude
channel of eq. 10 is affine in its input, xi'' = f + g u, so f and g are taken from the model's
own expression (f = xi'' at u = 0, g = d xi''/du) and u = (nu - f) / g. The position channels
have no input of their own: their accelerations [ax, ay, az + g] fix the thrust direction, and
the exact Euler angles that point the body z axis along it are (errata E5)
    sin(phi_d) = m (ax sin psi - ay cos psi) / T,
    sin(theta_d) = m (ax cos psi + ay sin psi) / (T cos phi_d),   T = m |[ax, ay, az + g]|.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from quadgen.codegen import model
from quadgen.codegen.laws.channels import ChannelDesign

# Layout of the vectors (docs/c_api.md).
REFERENCE_NAMES = ("x_d", "y_d", "z_d", "psi_d", "dx_d", "dy_d", "dz_d", "dpsi_d",
                   "ddx_d", "ddy_d", "ddz_d", "ddpsi_d")
ATTITUDE_REFERENCE_NAMES = ("phi_d", "theta_d", "psi_d", "U1")
MEMORY_NAMES = ("int_x", "int_y", "int_z", "int_phi", "int_theta", "int_psi", "w2_1", "w2_2", "w2_3", "w2_4")
COMMAND_NAMES = ("U1", "U2", "U3", "U4", "phi_d", "theta_d", "w2_1", "w2_2", "w2_3", "w2_4")
NR, NA, NM, NU = len(REFERENCE_NAMES), len(ATTITUDE_REFERENCE_NAMES), len(MEMORY_NAMES), len(COMMAND_NAMES)
ROTOR_MEMORY = slice(MEMORY_NAMES.index("w2_1"), MEMORY_NAMES.index("w2_4") + 1)  # the last step's w2
_R = {n: i for i, n in enumerate(REFERENCE_NAMES)}
_M = {n: i for i, n in enumerate(MEMORY_NAMES)}
_X = model.IDX


@dataclass(frozen=True)
class Limits:
    """Guards the firmware needs as much as the simulation (all from [controller])."""

    dt: float                 # controller period (s)
    max_tilt: float           # rad
    integrator_limit: float
    min_thrust_ratio: float   # thrust never below this share of m g
    min_cos_tilt: float       # 1/(cos phi cos theta) protected below this


def clamp(value, limit):
    return ca.fmin(ca.fmax(value, -limit), limit)


def affine_channel(accel: ca.SX, u: ca.SX) -> tuple[ca.SX, ca.SX]:
    """xi'' = f + g u (eq. 10 is affine in each input): return (f, g) from the model expression."""
    g = ca.jacobian(accel, u)
    f = ca.substitute(accel, u, ca.SX(0))
    return f, g


class Cascade:
    """Builds the CasADi step functions of one law from its channel design and parameters."""

    def __init__(self, design: ChannelDesign, quad: dict[str, float], limits: Limits, frame: str):
        self.design = design
        self.quad = quad
        self.frame = frame
        self.limits = limits

    # --- pieces -------------------------------------------------------------------------
    def _integrate(self, chi, e):
        """Forward-Euler integral with anti-windup clamp; untouched if the law has none."""
        if not self.design.uses_integrator:
            return chi
        return clamp(chi + self.limits.dt * e, self.limits.integrator_limit)

    def _attitude_inputs(self, X, att_ref, U1, omega_r, mem):
        """U2..U4 from the attitude channels, the model's phi'', theta'', psi'' inverted."""
        U = ca.SX.sym("U", 4)
        accel = model.dynamics(X, ca.vertcat(U1, U[1], U[2], U[3]), omega_r, self.quad)
        nu_design = self.design.virtual_accel
        inputs, next_int = [], []
        for k, (angle, gain_key) in enumerate((("phi", "phi"), ("theta", "theta"), ("psi", "psi"))):
            i_angle = _X[angle]
            e = att_ref[k] - X[i_angle]
            de = -X[i_angle + 3]  # attitude references are held between ticks (d/dt = 0)
            chi = mem[_M[f"int_{angle}"]]
            nu = nu_design(gain_key, e, de, ca.SX(0), chi)
            f, g = affine_channel(accel[i_angle + 3], U[k + 1])
            u_k = (nu - f) / g
            inputs.append(ca.substitute(u_k, U, ca.SX.zeros(4)))  # f, g depend on no other U
            next_int.append(self._integrate(chi, e))
        return inputs, next_int

    def _position(self, X, ref, mem):
        """Altitude -> U1 and x/y -> exact attitude references (phi_d, theta_d)."""
        q, lim = self.quad, self.limits
        nus, next_int = [], []
        for axis, gain_key in (("x", "xy"), ("y", "xy"), ("z", "z")):
            i = _X[axis]
            e = ref[_R[f"{axis}_d"]] - X[i]
            de = ref[_R[f"d{axis}_d"]] - X[i + 3]
            chi = mem[_M[f"int_{axis}"]]
            nus.append(self.design.virtual_accel(gain_key, e, de, ref[_R[f"dd{axis}_d"]], chi))
            next_int.append(self._integrate(chi, e))
        ax, ay, az = nus
        # Thrust acceleration along body z is never below min_thrust_ratio * g (1/U1 protected).
        a_up = ca.fmax(az + q["g"], lim.min_thrust_ratio * q["g"])
        psi = X[_X["psi"]]
        cpsi, spsi = ca.cos(psi), ca.sin(psi)
        a_norm = ca.sqrt(ax * ax + ay * ay + a_up * a_up)
        max_sin = math.sin(lim.max_tilt)
        sin_phi_d = clamp((ax * spsi - ay * cpsi) / a_norm, max_sin)  # asin argument clamped
        phi_d = ca.asin(sin_phi_d)
        sin_theta_d = clamp((ax * cpsi + ay * spsi) / (a_norm * ca.cos(phi_d)), max_sin)
        theta_d = ca.asin(sin_theta_d)
        # U1 from the model's z'' = f + g U1, g = cos(phi) cos(theta) / m protected near zero.
        U1 = ca.SX.sym("U1")
        zero_torques = ca.SX.zeros(3)
        accel = model.dynamics(X, ca.vertcat(U1, zero_torques), ca.SX(0), q)
        f, g = affine_channel(accel[_X["vz"]], U1)
        g_min = lim.min_cos_tilt / q["m"]
        # (g + f) first: f is -g without a disturbance model, and CasADi folds the constant sum
        thrust = (a_up - (q["g"] + f)) / ca.fmax(g, g_min)
        return thrust, phi_d, theta_d, next_int

    def _finish(self, X, att_ref, U1, mem, outer_int):
        # the gyroscopic term's rotor sum from the rotor speeds last commanded (memory holds w2)
        omega_r = model.gyro_speed(ca.sqrt(mem[ROTOR_MEMORY]), self.frame)
        torques, att_int = self._attitude_inputs(X, att_ref, U1, omega_r, mem)
        U = ca.vertcat(U1, *torques)
        w2 = model.mixer(U, self.quad, self.frame)
        command = ca.vertcat(U, att_ref[0], att_ref[1], w2)
        mem_next = ca.vertcat(*outer_int, *att_int, w2)
        return command, mem_next

    # --- the two step functions (docs/c_api.md) ------------------------------------------
    def step_function(self) -> ca.Function:
        X, ref, mem = ca.SX.sym("state", model.NX), ca.SX.sym("reference", NR), ca.SX.sym("memory", NM)
        U1, phi_d, theta_d, outer_int = self._position(X, ref, mem)
        att_ref = ca.vertcat(phi_d, theta_d, ref[_R["psi_d"]])
        command, mem_next = self._finish(X, att_ref, U1, mem, outer_int)
        return ca.Function(f"{self.design.name.replace('-', '_')}_step", [X, ref, mem], [command, mem_next],
                           ["state", "reference", "memory"], ["command", "memory_next"])

    def attitude_step_function(self) -> ca.Function:
        X, att, mem = ca.SX.sym("state", model.NX), ca.SX.sym("attitude_reference", NA), ca.SX.sym("memory", NM)
        max_tilt = self.limits.max_tilt
        att_ref = ca.vertcat(clamp(att[0], max_tilt), clamp(att[1], max_tilt), att[2])
        outer_int = [mem[_M["int_x"]], mem[_M["int_y"]], mem[_M["int_z"]]]
        command, mem_next = self._finish(X, att_ref, att[3], mem, outer_int)
        return ca.Function(f"{self.design.name.replace('-', '_')}_attitude_step", [X, att, mem],
                           [command, mem_next], ["state", "attitude_reference", "memory"],
                           ["command", "memory_next"])
