"""Gusty wind for the Monte Carlo: Dryden-like turbulence plus discrete 1-cosine gusts, as a force.

Turbulence (MIL-F-8785C, low altitude, h < 1000 ft), from the mean wind speed W20 at 20 ft:
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,            L_u = L_v = h / (0.177 + 0.000823 h)^1.2          (h and L in feet)
Each component is a first-order Gauss-Markov process (white noise through 1/(1 + T s)) with the
standard deviation sigma_i and the correlation time T_i = L_i / V, V = W20: the vehicle hovers
(the seed spiral flies at most 0.63 m/s), so the frozen turbulence field is carried past it by the
mean wind (Taylor). This is "Dryden-like": the Dryden u spectrum is exactly first order, the v and
w spectra are second order and are approximated here by the first-order one with the same
sigma and L. Sampled exactly (x_{k+1} = a x_k + sigma sqrt(1 - a^2) n_k, a = exp(-dt/T)) and
started from the stationary distribution, so std and correlation time hold from t = 0.

u is along the mean wind (horizontal, heading drawn per run), v horizontal across it, w vertical.

Force on the plant: quadratic drag of the air velocity, F = 1/2 rho CdA |v| v (inertial frame,
z up), rho = 1.225 kg/m^3, CdA = DRAG_AREA = 0.05 m^2 on every axis (a ~0.5 m quadrotor's frame,
motors and rotors seen edge-on; an assumption, not a measurement). The vehicle's own velocity is
left out of v (it is at most 0.63 m/s on the seed spiral, against winds of several m/s), so the
force is open-loop and precomputed per tick. No torque is applied.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

FT = 0.3048               # m per foot
REFERENCE_ALTITUDE = 6.1  # m (20 ft): the mean height of the seed spiral (0 -> 12 m in 60 s)
AIR_DENSITY = 1.225       # kg/m^3
DRAG_AREA = 0.05          # m^2, C_D * A on every axis
GUST_PERIOD = 20.0        # s of flight per discrete gust
GUST_LENGTH = (1.0, 3.0)  # s, uniform
GUST_AMPLITUDE = (0.5, 1.0)  # times W20, uniform: a gust up to doubles the mean wind


@dataclass(frozen=True)
class Turbulence:
    """Per-component standard deviation (m/s) and correlation time (s) of u, v, w."""

    sigma: tuple[float, float, float]
    tau: tuple[float, float, float]
    length: tuple[float, float, float]  # m, the length scales L_u, L_v, L_w


def mil8785c_low_altitude(w20: float, altitude: float = REFERENCE_ALTITUDE) -> Turbulence:
    """MIL-F-8785C low-altitude intensities and length scales for a mean wind w20 (m/s) at 20 ft."""
    if not (math.isfinite(w20) and w20 >= 0):
        raise ValueError(f"wind speed must be >= 0, got {w20}")
    h = altitude / FT
    sigma_w = 0.1 * w20
    k = 0.177 + 0.000823 * h
    sigma_uv = sigma_w / k ** 0.4
    l_w, l_uv = h * FT, h / k ** 1.2 * FT
    lengths = (l_uv, l_uv, l_w)
    taus = tuple(L / w20 if w20 > 0 else math.inf for L in lengths)
    return Turbulence(sigma=(sigma_uv, sigma_uv, sigma_w), tau=taus, length=lengths)  # type: ignore[arg-type]


def gauss_markov(rng: np.random.Generator, n: int, dt: float, sigma: float, tau: float) -> np.ndarray:
    """n samples of a stationary first-order Gauss-Markov process (std sigma, correlation time tau)."""
    if sigma == 0 or n == 0:
        return np.zeros(n)
    a = math.exp(-dt / tau)
    white = rng.standard_normal(n)
    x0 = sigma * rng.standard_normal()
    # x_k = a x_{k-1} + sigma sqrt(1 - a^2) n_k with x_{-1} = x0 ~ N(0, sigma^2): stationary from k = 0
    out, _ = lfilter([sigma * math.sqrt(1 - a * a)], [1.0, -a], white, zi=[a * x0])
    return out


@dataclass(frozen=True)
class Gust:
    start: float      # s
    length: float     # s
    amplitude: float  # m/s at the peak
    heading: float    # rad, horizontal direction the gust blows towards


def one_minus_cosine(t: np.ndarray, gust: Gust) -> np.ndarray:
    """Gust speed: A/2 (1 - cos(2 pi (t - t0) / T)) on [t0, t0 + T], zero elsewhere."""
    tau = (t - gust.start) / gust.length
    inside = (tau >= 0) & (tau <= 1)
    return np.where(inside, 0.5 * gust.amplitude * (1 - np.cos(2 * math.pi * tau)), 0.0)


@dataclass(frozen=True)
class WindDraw:
    """One run's wind: mean speed and heading, the gusts, a seed for the turbulence sequence."""

    speed: float
    heading: float
    gusts: tuple[Gust, ...]
    seed: int


def draw_wind(rng: np.random.Generator, speed: float, duration: float) -> WindDraw:
    """Draw the heading, gusts and turbulence seed (always the same number of draws from rng)."""
    heading = rng.uniform(0, 2 * math.pi)
    n_gusts = max(1, int(round(duration / GUST_PERIOD)))
    gusts = []
    for _ in range(n_gusts):
        length = rng.uniform(*GUST_LENGTH)
        start = rng.uniform(0, max(duration - length, 0.0))
        gusts.append(Gust(start, length, speed * rng.uniform(*GUST_AMPLITUDE), rng.uniform(0, 2 * math.pi)))
    return WindDraw(speed=speed, heading=heading, gusts=tuple(gusts), seed=int(rng.integers(2 ** 63)))


def wind_velocity(draw: WindDraw, t: np.ndarray, altitude: float = REFERENCE_ALTITUDE) -> np.ndarray:
    """(N, 3) air velocity in the inertial frame (z up) at the times t (uniform spacing)."""
    n = len(t)
    out = np.zeros((n, 3))
    if draw.speed == 0 or n == 0:
        return out
    dt = float(t[1] - t[0]) if n > 1 else 1.0
    turb = mil8785c_low_altitude(draw.speed, altitude)
    rng = np.random.default_rng(draw.seed)
    u, v, w = (gauss_markov(rng, n, dt, s, tau) for s, tau in zip(turb.sigma, turb.tau))
    c, s = math.cos(draw.heading), math.sin(draw.heading)
    out[:, 0] = (draw.speed + u) * c - v * s
    out[:, 1] = (draw.speed + u) * s + v * c
    out[:, 2] = w
    for g in draw.gusts:
        speed = one_minus_cosine(t, g)
        out[:, 0] += speed * math.cos(g.heading)
        out[:, 1] += speed * math.sin(g.heading)
    return out


def drag_force(air_velocity: np.ndarray, drag_area: float = DRAG_AREA) -> np.ndarray:
    """Quadratic drag F = 1/2 rho CdA |v| v, (N, 3) in N."""
    speed = np.linalg.norm(air_velocity, axis=1, keepdims=True)
    return 0.5 * AIR_DENSITY * drag_area * speed * air_velocity


def wind_disturbance(draw: WindDraw, t: np.ndarray) -> np.ndarray:
    """(N, 6) force/torque rows for `simulate(..., external=...)`: the drag force, zero torque."""
    out = np.zeros((len(t), 6))
    out[:, :3] = drag_force(wind_velocity(draw, t))
    return out
