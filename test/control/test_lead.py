"""Lead filter against the continuous-time result: lead (1 + T s)/(1 + T_f s) then lag 1/(1 + T s) = 1/(1 + T_f s)."""
import math

import numpy as np
import pytest
from scipy import signal

from vortex_control.lead import LeadCompensator, LeadError


def test_lead_cancels_first_order_lag():
    T, Tf, dt = 0.4, 0.1, 0.002
    lead = LeadCompensator(T, Tf, dt, n=1)
    lead.step(np.zeros(1))                 # initialise at rest
    y = 0.0
    out = []
    for _ in range(1000):
        u = lead.step(np.ones(1))[0]
        y = u + (y - u) * math.exp(-dt / T)   # exact ZOH of the thruster lag
        out.append(y)
    t = dt * np.arange(1, 1001)
    # oracle: continuous step response of the cascade, 1/(1 + Tf s)
    np.testing.assert_allclose(out, 1 - np.exp(-t / Tf), atol=0.02)
    # without the lead the same lag is 4x slower
    assert 1 - math.exp(-0.1 / T) < 0.25 and out[49] > 0.6


def test_lead_is_the_continuous_transfer_function_at_low_frequency():
    T, Tf, dt = 0.4, 0.1, 0.001
    lead = LeadCompensator(T, Tf, dt, n=1)
    t = np.arange(0, 20, dt)
    x = np.sin(0.5 * t)
    y = np.array([lead.step(np.array([v]))[0] for v in x])
    _, y_ref, _ = signal.lsim(signal.lti([T, 1], [Tf, 1]), x, t)
    np.testing.assert_allclose(y[5000:], y_ref[5000:], atol=2e-3)


def test_no_kick_passthrough_and_steady_state():
    lead = LeadCompensator(0.4, 0.1, 0.02)
    x = np.arange(6.0)
    np.testing.assert_array_equal(lead.step(x), x)      # first sample initialises
    for _ in range(200):
        y = lead.step(x)
    np.testing.assert_allclose(y, x)                     # DC gain 1
    off = LeadCompensator(0.0, 0.1, 0.02)
    np.testing.assert_array_equal(off.step(x + 1), x + 1)


@pytest.mark.parametrize("args", [(-0.1, 0.1, 0.02), (0.4, 0.0, 0.02), (0.4, 0.1, float("nan"))])
def test_bad_parameters(args):
    with pytest.raises(LeadError):
        LeadCompensator(*args)


def test_lead_acts_on_the_attainable_wrench():
    # a feedforward spike far beyond the thrusters, then a modest positive demand: acting on the
    # raw input the lead's undershoot drives the output the wrong way (the extra turns on the
    # random walks); acting on the attainable part (here a clip to +-38.5) it keeps the sign
    x = [0.0, 0.0, 8810.0, -221.0] + [20.0] * 30
    clip = lambda w: np.clip(w, -38.5, 38.5)  # noqa: E731
    raw = LeadCompensator(0.4, 0.1, 0.02, n=1)
    sat = LeadCompensator(0.4, 0.1, 0.02, n=1, attainable=clip)
    y_raw = [clip(raw.step(np.array([v])))[0] for v in x]
    y_sat = [clip(sat.step(np.array([v])))[0] for v in x]
    assert min(y_raw[4:]) == -38.5                       # delivered with the opposite sign
    assert min(y_sat[4:]) > 0.0                          # never the wrong way
    # oracle: the lead on the clipped input by hand, y = x + (T/T_f - 1)(x - w)
    w, out = None, []
    a = 1.0 - math.exp(-0.02 / 0.1)
    for v in x:
        c = float(np.clip(v, -38.5, 38.5))
        w = c if w is None else w
        d = c - w
        w += a * d
        out.append(c + 3.0 * d)
    np.testing.assert_allclose([sat_y for sat_y in y_sat], np.clip(out, -38.5, 38.5), rtol=1e-12)
