"""Battery and power model from Python: batch helpers for logged flights, presets, errors."""
import math

import numpy as np
import pytest

import quadpath as q

KTOL = 1e-9


def test_constant_current_series_matches_the_analytic_soc():
    t = np.arange(0.0, 360.25, 0.5)  # 0 ... 360 s
    out = q.battery_discharge(t, current=np.full(t.size, 5.0))
    expected = 1.0 - 5.0 * t / (3600.0 * 1.05)
    np.testing.assert_allclose(out["soc"], expected, atol=1e-9)
    assert out["charge_mah"].iloc[-1] == pytest.approx(500.0, abs=1e-6)
    assert list(out.columns) == ["time", "soc", "voltage", "current", "energy_wh", "charge_mah", "consumed_soc",
                                 "status"]
    assert (out["status"] == "Ok").all()


def test_power_series_delivers_the_requested_energy():
    t = np.linspace(0.0, 600.0, 6001)
    p = 50.0 + 10.0 * np.sin(t / 30.0)
    out = q.battery_discharge(t, power=p)
    expected_wh = np.sum(p[:-1] * np.diff(t)) / 3600.0
    assert out["energy_wh"].iloc[-1] == pytest.approx(expected_wh, rel=1e-9)
    assert np.all(np.diff(out["soc"]) < 0.0)
    # Voltage under load stays below the open-circuit voltage of the same SOC.
    b = q.Battery()
    assert np.all(out["voltage"].to_numpy()[1:] < 3 * b.cell_ocv(out["soc"].to_numpy()[1:]))


def test_irregular_sampling_uses_a_zero_order_hold():
    t = np.array([0.0, 1.0, 1.0, 4.0, 10.0])
    i = np.array([2.0, 7.0, 3.0, 1.0, 99.0])  # the last sample is never held
    out = q.battery_discharge(t, current=i)
    assert out["charge_mah"].iloc[-1] == pytest.approx((2.0 * 1 + 3.0 * 3 + 1.0 * 6) / 3.6, rel=1e-12)


def test_overload_is_flagged_and_skipped():
    b = q.Battery("3s1050")
    pmax = b.max_power()
    out = q.battery_discharge([0.0, 1.0, 2.0], power=[2.0 * pmax, 50.0, 0.0])
    assert out["status"].tolist()[1] == "Overload"
    assert out["soc"].iloc[1] == 1.0
    assert out["soc"].iloc[2] < 1.0


def test_battery_steps_and_presets():
    b = q.Battery(q.battery_preset("ardrone2_3s1050"))
    assert b.step_power(55.0, 1.0) == q.BatteryStatus.Ok
    s = b.state
    assert s.power == pytest.approx(55.0, rel=1e-9)
    # voltage is read at the end of the 1 s step (RC branch charged further), so V I is slightly below P.
    assert s.voltage * s.current == pytest.approx(55.0, rel=5e-3)
    assert s.voltage * s.current < 55.0
    assert "3S 1050 mAh" in repr(b)
    b.reset()
    assert b.state.soc == 1.0
    assert b.cell_ocv(np.array([0.0, 0.5, 1.0])) == pytest.approx([2.588, 3.833, 4.217], abs=1e-3)


@pytest.mark.parametrize("kwargs, field", [
    (dict(capacity=-1.0), "capacity"),
    (dict(r0=math.nan), "r0"),
    (dict(series_cells=0), "series_cells"),
    (dict(initial_soc=1.2), "initial_soc"),
])
def test_bad_battery_parameters_raise_value_error_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        q.Battery(q.BatteryParams(**kwargs))


def test_bad_series_raise_value_error():
    with pytest.raises(ValueError, match="exactly one"):
        q.battery_discharge([0.0, 1.0])
    with pytest.raises(ValueError, match="current must have as many samples"):
        q.battery_discharge([0.0, 1.0, 2.0], current=[1.0, 2.0])
    with pytest.raises(ValueError, match="non-decreasing"):
        q.battery_discharge([0.0, 2.0, 1.0], current=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="unknown name"):
        q.battery_discharge([0.0, 1.0], current=[1.0, 1.0], battery="6s9000")


def test_ardrone2_hovers_at_about_55_watts_and_power_from_speed():
    pm = q.PowerModel(q.power_preset("ardrone2"))
    assert pm.hover_power(q.vehicle_preset("ardrone2")) == pytest.approx(55.0, abs=1.0)
    p = q.power_from_speed(np.array([0.0, 1.4, 2.6, 3.6]))
    assert p.shape == (4,)
    assert np.all(np.abs(p / p[0] - 1.0) < 0.06)  # models.md section 3: flat at the paper's speeds
    assert q.power_from_speed(12.0) > 1.2 * p[0]
    assert q.power_from_speed(2.0, tilt=0.2) > q.power_from_speed(2.0, tilt=0.0)
    with pytest.raises(ValueError, match="speed"):
        q.power_from_speed([1.0, math.nan])
    with pytest.raises(ValueError, match="motor_efficiency"):
        q.PowerModel(q.PowerParams(motor_efficiency=0.0))
