"""vortex_control.thruster_interface against the published T200 data itself: the force limits are
the curve's ends at the supply voltage, the map is monotone, gives neutral at zero force and
pulses outside the dead band otherwise, and inverts the curve exactly where the measurements
grow and within two 4 us table steps where they dip;
direction, trim, limits and channels as the vehicle file says."""
import numpy as np
import pytest
import yaml

from conftest import REPO
from vortex_common.config import ConfigError
from vortex_control.thruster_interface import (NEUTRAL_US, InterfaceError, InterfaceParams,
                                               PwmMap, ThrustCurve, load_interface,
                                               load_thrust_table)

RAW = yaml.safe_load((REPO / "config" / "t200_curve.yaml").read_text())
G0 = 9.80665
PWM = np.array(RAW["pwm_us"], dtype=float)


def raw(volts):
    return np.array(RAW["thrust_kgf"][volts]) * G0


@pytest.fixture(scope="module")
def table():
    return load_thrust_table()


@pytest.fixture(scope="module")
def curve12(table):
    return ThrustCurve(table, 12.0)


def test_table_is_the_published_data(table):
    assert table.voltages.tolist() == [10.0, 12.0, 14.0, 16.0, 18.0, 20.0]
    assert table.pwm_us.tolist() == list(range(1100, 1901, 4))
    np.testing.assert_allclose(table.thrust_N[1], raw(12))
    assert "September 2019" in table.source
    # the 14 V sheet, not the copy of the 10 V one some CSV exports carry
    assert not np.allclose(table.thrust_N[2], table.thrust_N[0])


@pytest.mark.parametrize("volts", [10, 12, 14, 16, 18, 20])
def test_force_limits_are_the_ends_of_the_curve(table, volts):
    c = ThrustCurve(table, float(volts))
    assert c.f_max == pytest.approx(raw(volts).max(), abs=1e-12)       # full forward
    assert c.f_min == pytest.approx(raw(volts).min(), abs=1e-12)       # full reverse


def test_12_volt_limits_and_the_thesis(curve12):
    # At 12 V this curve gives 3.714 / -2.917 kgf; the thesis's table 3.1 quotes the T200's
    # earlier rating 3.55 / 3.0 kgf (34.8 / 29.4 N): within 5 % forward, 3 % reverse.
    assert curve12.f_max == pytest.approx(3.7142 * G0, abs=1e-9)
    assert curve12.f_min == pytest.approx(-2.9166 * G0, abs=1e-9)
    assert abs(curve12.f_max / 34.8 - 1) < 0.05 and abs(curve12.f_min / -29.4 - 1) < 0.03


def test_voltage_is_interpolated_linearly(table):
    c13 = ThrustCurve(table, 13.0, deadband_us=0.0)
    mid = 0.5 * (raw(12) + raw(14))
    for p, f in zip(PWM[::10], mid[::10]):
        if f > 0:           # the monotone envelope equals the data where the data grows
            assert c13.thrust(p) >= f - 1e-12
    assert c13.f_max == pytest.approx(mid.max(), abs=1e-12)
    with pytest.raises(ConfigError, match="supply_voltage_V: must be <= 20"):
        ThrustCurve(table, 24.0)


def test_monotone_with_neutral_at_zero_and_no_pulse_in_the_dead_band(curve12):
    forces = np.linspace(curve12.f_min, curve12.f_max, 4001)
    pulses = np.array([curve12.pwm(f) for f in forces])
    assert np.all(np.diff(pulses) >= 0.0)
    assert curve12.pwm(0.0) == NEUTRAL_US
    nonzero = pulses[forces != 0.0]
    assert np.all(np.abs(nonzero - NEUTRAL_US) >= 25.0)                 # outside the band
    # the smallest forces start where the measured thrust starts (1536 / 1464 us at 12 V)
    assert curve12.pwm(1e-6) == pytest.approx(1536.0, abs=1e-3)
    assert curve12.pwm(-1e-6) == pytest.approx(1464.0, abs=1e-3)
    thrust = [curve12.thrust(p) for p in np.linspace(1100, 1900, 801)]
    assert np.all(np.diff(thrust) >= 0.0)
    assert curve12.thrust(1500.0) == 0.0 and curve12.thrust(1520.0) == 0.0


@pytest.mark.parametrize("volts", [10.0, 12.0, 14.0, 16.0, 20.0])
def test_inverts_the_curve_within_its_resolution(table, volts):
    c = ThrustCurve(table, volts)
    f_raw = np.array([np.interp(volts, table.voltages, table.thrust_N[:, i])
                      for i in range(PWM.size)])
    exact = 0
    for side in (PWM > NEUTRAL_US, PWM < NEUTRAL_US):
        order = np.flatnonzero(side) if side[-1] else np.flatnonzero(side)[::-1]   # outwards
        p, f = PWM[order], f_raw[order]
        env = (np.maximum if side[-1] else np.minimum).accumulate(f)
        for i in range(len(p)):
            if f[i] == 0.0:
                continue
            # a pulse of the table: the map finds it, or (where a measurement dips below one
            # nearer neutral, by < 0.015 kgf) the smaller pulse of its envelope, < 2 steps off
            assert abs(c.pwm(f[i]) - p[i]) <= 8.0, (p[i], f[i], c.pwm(f[i]))
            if f[i] == env[i] and (i == 0 or abs(env[i]) > abs(env[i - 1])):
                assert c.pwm(f[i]) == pytest.approx(p[i], abs=1e-9)       # exactly, where it grows
                exact += 1
    assert exact > 150
    # and forward after inverse is the identity on the whole range (piecewise linear)
    for f in np.linspace(c.f_min, c.f_max, 301):
        assert c.thrust(c.pwm(f)) == pytest.approx(f, abs=1e-9)


def interface(**change):
    base = {"deadband_us": 25}
    base.update(change)
    return InterfaceParams.from_dict(base, 8, "vehicle.yaml: thrusters.interface")


def test_pwm_map_directions_trim_channels_and_limits(curve12):
    m = PwmMap(curve12, interface())
    f = [0.0, 10.0, -10.0, 36.0, -28.0, 0.5, -0.5, 0.0]
    base = m.pulses(f)
    assert base[0] == base[7] == NEUTRAL_US
    assert base == [NEUTRAL_US if x == 0 else int(round(curve12.pwm(x))) for x in f]
    r = PwmMap(curve12, interface(direction=[1, -1, 1, 1, 1, 1, 1, 1],
                                  pwm_offset_us=[0, 0, 7, 0, 0, 0, 0, 0],
                                  esc_channel=[7, 6, 5, 4, 3, 2, 1, 0])).pulses(f)
    assert r[6] == 2 * NEUTRAL_US - base[1]               # thruster 1 mirrored, on channel 6
    assert r[5] == base[2] + 7                            # thruster 2 trimmed, on channel 5
    assert r[7] == NEUTRAL_US                             # zero force stays exactly neutral
    narrow = PwmMap(curve12, interface(pwm_min_us=[1200] * 8, pwm_max_us=[1800] * 8))
    assert narrow.f_max[0] == pytest.approx(curve12.thrust(1800.0))
    assert narrow.f_min[0] == pytest.approx(curve12.thrust(1200.0))
    before = narrow.saturated
    p = narrow.pulses([40.0, -40.0, 1, 1, 1, 1, 1, 1])
    assert p[0] <= 1800 and p[1] >= 1200 and narrow.saturated == before + 2
    with pytest.raises(InterfaceError, match="expected 8 values"):
        m.pulses([1.0] * 7)
    with pytest.raises(InterfaceError, match="thruster 3 is nan"):
        m.pulses([0, 0, 0, float("nan"), 0, 0, 0, 0])


@pytest.mark.parametrize("change, match", [
    ({"direction": [1, 1, 1, 0, 1, 1, 1, 1]}, r"direction: each must be \+1 or -1"),
    ({"direction": [1, 1]}, "direction: expected 8 integers"),
    ({"esc_channel": [0, 0, 1, 2, 3, 4, 5, 6]}, "each channel 0..7 once"),
    ({"pwm_min_us": [1490] * 8}, "no thrust outside the dead band"),
    ({"pwm_max_us": [2500] * 8}, "outside 1500..2000"),
    ({"pwm_offset_us": [0.5] * 8}, "expected 8 integers"),
    ({"deadband_us": -1}, "deadband_us: must be >= 0"),
    ({"voltage": 12}, "unknown field 'voltage'"),
])
def test_bad_interface_sections(change, match):
    with pytest.raises(ConfigError, match=match):
        interface(**change)


def test_the_vehicle_file_interface(vehicle):
    p = load_interface(REPO / "config" / "vehicle.yaml", vehicle.thrusters.count)
    assert p.direction == (1,) * 8 and p.esc_channel == tuple(range(8))
    assert p.deadband_us == 25.0
