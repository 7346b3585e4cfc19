"""Summary events: the maximum head retraction (most prominent S-shape) and the
robustness of every event to +-2 % on each calibrated parameter (issue 10, scope 1)."""

from __future__ import annotations

import numpy as np
import pytest

from bmh.errors import InputError
from bmh.responses import RETRACTION_EXTENSION_THRESHOLD_DEG, end_stop_first_reached_s, max_head_retraction


def _curves():
    # hand-made: OC retracts to -5 mm at 60 ms, the head starts to extend at 70 ms, the OC
    # then goes further rearward (-6 mm at 200 ms) while the head is extended: that later,
    # deeper minimum is extension (C shape), not retraction
    t = np.arange(0, 0.3001, 0.001)
    oc = np.where(t < 0.06, -5e-3 * t / 0.06, -5e-3 + 2e-3 * (t - 0.06) / 0.04)
    oc = np.where(t > 0.10, -3e-3 - 3e-3 * np.sin(np.pi * (t - 0.10) / 0.2), oc)
    head = np.where(t < 0.07, -0.5, 40.0 * (t - 0.07))
    return t, oc, head


def test_retraction_is_the_minimum_before_the_head_extends():
    t, oc, head = _curves()
    r = max_head_retraction(t, oc, head, threshold_deg=2.0)
    assert r["time_s"] == pytest.approx(0.060)
    assert r["value_m"] == pytest.approx(-5e-3)
    # head > 2 deg first at 40 (t - 0.07) > 2 -> t > 0.12 s
    assert r["window_end_s"] == pytest.approx(0.121)
    assert not r["at_window_end"]
    # the global minimum (the old definition) is the extension phase at 200 ms
    assert t[np.argmin(oc)] == pytest.approx(0.2)


def test_retraction_window_end_and_never_extended():
    t, oc, head = _curves()
    # the OC still moving rearward when the head extends: the event is the window end
    oc2 = -1e-2 * t
    r = max_head_retraction(t, oc2, head, threshold_deg=2.0)
    assert r["time_s"] == pytest.approx(0.120)
    assert r["at_window_end"]
    # the head never extends past the threshold: the whole run is the window
    r = max_head_retraction(t, oc, np.zeros_like(t), threshold_deg=2.0)
    assert r["window_end_s"] is None
    assert r["time_s"] == pytest.approx(0.2)
    # the default threshold is the documented one
    assert max_head_retraction(t, oc, head)["threshold_deg"] == RETRACTION_EXTENSION_THRESHOLD_DEG == 2.0


def test_shipped_model_retraction_in_the_s_shape():
    from bmh.run import simulate

    s = simulate(criteria=False).summary
    hr = s["head_retraction"]
    assert s["events"]["max_head_retraction_s"] == hr["time_s"]
    assert hr["value_m"] < 0
    # the head is not extended past the threshold at the event
    r = simulate(criteria=False)
    ds = r.responses
    k = int(np.argmin(np.abs(ds["time_s"].values - hr["time_s"])))
    assert ds["head_rel_t1_rot_deg"].values[k] <= RETRACTION_EXTENSION_THRESHOLD_DEG


def test_events_robust_to_2_percent_on_every_calibrated_parameter():
    """+-2 % on each of the 38 calibrated parameters of the shipped calibration (76 runs;
    a plane angle by 2 % of its tilt: test below) moves no event by more than 10 ms. With
    the old definition (global minimum of oc_rel_t1_x_m) 9 of 68 such runs moved the
    retraction from 89 to ~216 ms."""
    from bmh.calibration import load_targets
    from bmh.validation.robustness import event_robustness

    res = event_robustness("bmh50m", "jari", "himmetoglu2009_physio")
    assert len(res["rows"]) == 2 * len(load_targets("himmetoglu2009_physio").parameters) == 2 * 38
    assert all("error" not in r for r in res["rows"])
    assert res["failing"] == [], res["failing"]
    assert res["max_shift_s"]["max_head_retraction_s"] <= 0.010
    assert res["max_shift_s"]["pelvis_seatback_separation_s"] <= 0.010


def test_plane_angles_are_perturbed_relative_to_their_tilt():
    from bmh.validation.robustness import perturbed_value

    # a pan whose normal is 101.5 deg from +x is tilted 11.5 deg from horizontal: +2 % of
    # the tilt is 0.23 deg (not 2.03 deg); a back at 20 deg from vertical moves 0.4 deg
    assert perturbed_value(["seat.planes.seat_pan.normal_angle"], 101.5, 0.02) == pytest.approx(101.73)
    assert perturbed_value(["seat.planes.seat_pan.normal_angle"], 101.5, -0.02) == pytest.approx(101.27)
    assert perturbed_value(["seat.planes.seat_back.normal_angle"], 20.0, 0.02) == pytest.approx(20.4)
    assert perturbed_value(["seat.planes.floor.normal_angle"], 88.0, 0.02) == pytest.approx(87.96)
    # the same tilt rule for an angle written in rad; a non-angle unit is refused
    assert perturbed_value(["seat.planes.seat_pan.normal_angle"], np.radians(101.5), 0.02, "rad") == pytest.approx(
        np.radians(101.73))
    with pytest.raises(InputError, match=r"seat_pan\.normal_angle: unit 'mm', expected an angle unit"):
        perturbed_value(["seat.planes.seat_pan.normal_angle"], 101.5, 0.02, "mm")
    # any other parameter: 2 % of its value
    assert perturbed_value(["joints.t3.stiffness"], 600.0, -0.02) == pytest.approx(588.0)


def test_end_stop_first_reached_is_the_first_sample_strictly_beyond_the_rom():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    # joint 0 passes its upper limit (10) at t = 0.2, joint 1 sits exactly on its lower
    # limit (-5: not beyond) and then passes it at 0.4, joint 2 stays inside
    d = np.array([[0.0, 0.0, 1.0], [9.0, -5.0, 2.0], [10.5, -5.0, 3.0], [9.0, -4.0, 2.0], [11.0, -5.1, 1.0]])
    got = end_stop_first_reached_s(t, d, np.array([-3.0, -5.0, -20.0]), np.array([10.0, 8.0, 20.0]))
    assert got == [pytest.approx(0.2), pytest.approx(0.4), None]


def test_a_registered_event_is_in_the_summary():
    """An event is one registered function: the summary's events evaluate the registry (a
    key registered twice is refused)."""
    import numpy as np

    from bmh.responses import EVENTS, register_event
    from bmh.run import simulate

    @register_event("test_t1_10mm_back_s", "first time T1 is 10 mm rearward (test)")
    def _t1_back(ctx):
        idx = np.flatnonzero(ctx.channel("t1_x_m") <= -0.010)
        return float(ctx.t[idx[0]]) if idx.size else None

    try:
        res = simulate("bmh50m", "jari", criteria=False)
        x, t = res.responses["t1_x_m"].values, res.responses["time_s"].values
        want = float(t[np.flatnonzero(x <= -0.010)[0]])  # T1 moves 43 mm rearward in JARI
        assert res.summary["events"]["test_t1_10mm_back_s"] == want
        with pytest.raises(ValueError, match="registered already"):
            register_event("test_t1_10mm_back_s", "again")(_t1_back)
    finally:
        del EVENTS["test_t1_10mm_back_s"]
