"""The wind model: turbulence statistics against its parameters (within sampling error), gusts, drag."""
import math

import numpy as np
import pytest

from quadgen.codegen.robust import wind


def _ar1_std_error_of_std(sigma, a, n):
    # var(s^2) ~ 2 sigma^4 / n * (1 + a^2) / (1 - a^2) for a stationary AR(1); s.e.(s) = s.e.(s^2) / (2 sigma)
    return math.sqrt(2 * sigma ** 4 / n * (1 + a * a) / (1 - a * a)) / (2 * sigma)


def _bartlett_se(a, k, n):
    # Bartlett's large-sample variance of the lag-k sample autocorrelation of an AR(1) with coefficient a
    return math.sqrt(((1 + a * a) * (1 - a ** (2 * k)) / (1 - a * a) - 2 * k * a ** (2 * k)) / n)


def _autocorr(x, k):
    x = x - x.mean()
    return float(np.dot(x[:-k], x[k:]) / np.dot(x, x))


@pytest.mark.parametrize("sigma,tau", [(1.3, 0.2), (0.4, 1.5)])
def test_gauss_markov_std_and_correlation_time(sigma, tau):
    dt, n = 0.01, 1_000_000
    x = wind.gauss_markov(np.random.default_rng(7), n, dt, sigma, tau)
    a = math.exp(-dt / tau)
    assert abs(x.std() - sigma) < 4 * _ar1_std_error_of_std(sigma, a, n)
    lag = int(round(tau / dt))  # the autocorrelation at the correlation time is 1/e
    assert abs(_autocorr(x, lag) - math.exp(-lag * dt / tau)) < 4 * _bartlett_se(a, lag, n)
    assert abs(_autocorr(x, 1) - a) < 4 * _bartlett_se(a, 1, n)


def test_gauss_markov_is_stationary_from_the_first_sample():
    # across many independent sequences, x_0 already has the stationary std
    sigma, tau, m = 2.0, 5.0, 20_000
    first = np.array([wind.gauss_markov(np.random.default_rng(i), 3, 0.01, sigma, tau)[0] for i in range(m)])
    assert abs(first.std() - sigma) < 4 * sigma / math.sqrt(2 * m)


def test_mil8785c_low_altitude_scales():
    t = wind.mil8785c_low_altitude(10.0, altitude=20 * wind.FT)
    assert t.sigma[2] == pytest.approx(1.0)           # sigma_w = 0.1 W20
    k = 0.177 + 0.000823 * 20
    assert t.sigma[0] == t.sigma[1] == pytest.approx(1.0 / k ** 0.4)
    assert t.length[2] == pytest.approx(20 * wind.FT)  # L_w = h
    assert t.length[0] == pytest.approx(20 / k ** 1.2 * wind.FT)
    assert t.tau[0] == pytest.approx(t.length[0] / 10.0)
    # the horizontal components are stronger and longer than the vertical one near the ground
    assert t.sigma[0] > t.sigma[2] and t.length[0] > t.length[2]


def test_wind_velocity_turbulence_matches_its_parameters():
    speed, heading, dt, n = 20.0, 0.7, 0.02, 500_000
    draw = wind.WindDraw(speed=speed, heading=heading, gusts=(), seed=3)
    v = wind.wind_velocity(draw, np.arange(n) * dt)
    c, s = math.cos(heading), math.sin(heading)
    u = v[:, 0] * c + v[:, 1] * s - speed   # along the mean wind
    lateral = -v[:, 0] * s + v[:, 1] * c
    turb = wind.mil8785c_low_altitude(speed)
    for comp, sigma, tau in zip((u, lateral, v[:, 2]), turb.sigma, turb.tau):
        a = math.exp(-dt / tau)
        assert abs(comp.std() - sigma) < 4 * _ar1_std_error_of_std(sigma, a, n)
        assert abs(comp.mean()) < 4 * sigma * math.sqrt((1 + a) / (1 - a) / n)
        lag = int(round(tau / dt))
        assert abs(_autocorr(comp, lag) - math.exp(-lag * dt / tau)) < 4 * _bartlett_se(a, lag, n)


def test_one_minus_cosine_gust():
    g = wind.Gust(start=2.0, length=2.0, amplitude=3.0, heading=0.0)
    t = np.arange(0, 6, 0.001)
    v = wind.one_minus_cosine(t, g)
    assert v[t < 2.0].max() == 0.0 and v[t > 4.0].max() == 0.0
    assert v.max() == pytest.approx(3.0, abs=1e-6) and t[np.argmax(v)] == pytest.approx(3.0, abs=1e-3)
    assert np.sum(v) * 0.001 == pytest.approx(3.0 * 2.0 / 2, rel=1e-3)  # mean of 1-cos is 1/2


def test_drag_is_quadratic_along_the_air_velocity():
    v = np.array([[3.0, 4.0, 0.0], [6.0, 8.0, 0.0], [0.0, 0.0, -2.0]])
    f = wind.drag_force(v)
    assert np.allclose(np.cross(f, v), 0) and np.all(np.sum(f * v, axis=1) > 0)
    assert f[1] == pytest.approx(4 * f[0])
    assert np.linalg.norm(f[0]) == pytest.approx(0.5 * wind.AIR_DENSITY * wind.DRAG_AREA * 25)


def test_no_wind_is_no_force():
    d = wind.draw_wind(np.random.default_rng(0), 0.0, 60.0)
    assert not wind.wind_disturbance(d, np.arange(1000) * 1e-3).any()
