"""The friction and drive family of the TurretPlant FMU: each law's defining property.

Short runs on the traverse axis (no unbalance) at standstill, viscous friction off, so that
the friction torque output is the law alone. Levels come from the FMU's start values.
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.fmi.runner import PlantRunner

TR = {"viscous_tr_nms": 0.0, "speed_kmh": 0.0}
RATIO = 1.5  # breakaway / Coulomb in these tests


@pytest.fixture(scope="module")
def d(turret_fmu2) -> dict[str, float]:
    """Start values of the parameters (never hard-coded here)."""
    with PlantRunner(2, fmu=turret_fmu2) as p:
        return {v.name: float(v.start) for v in p.md.modelVariables
                if v.causality in ("parameter", "input")}


def stribeck(d: dict, v: np.ndarray) -> np.ndarray:
    tc = d["friction_tr_nm"]
    vs = np.radians(d["stribeck_velocity_tr_dps"])
    return tc + (RATIO - 1.0) * tc * np.exp(-((v / vs) ** 2))


def speed_loop(params: dict, target: float, time: float = 3.0) -> dict:
    """Hold the traverse at ``target`` rad/s with a stiff PI loop; the last 0.5 s."""
    state = {"i": 0.0}
    with PlantRunner(2, {**TR, **params}) as p:
        tmax = p.get(["max_torque_tr_nm"])[0]

        def command(t: float) -> dict:
            e = target - p.get(["rel_rate_tr"])[0]
            state["i"] += 4e7 * e * 1e-3
            return {"u_tr": (2e6 * e + state["i"]) / tmax}

        r = p.run(time, 1e-3, ["rel_rate_tr", "friction_torque_tr"], inputs=command)
    return {k: v[-500:] for k, v in r.items()}


# ------------------------------------------------------------------ Stribeck


@pytest.mark.parametrize("law", [0, 1])
def test_breakaway_at_the_static_level_not_the_coulomb_level(d, law):
    """A slowly ramped torque starts the axis when it passes Fs = ratio x Fc."""
    tc, tmax = d["friction_tr_nm"], d["max_torque_tr_nm"]
    fs = RATIO * tc
    ramp = 2.0 * fs / 2.0  # N.m/s: to 2 Fs in 2 s, 3 N.m per step
    with PlantRunner(2, {**TR, "friction_law_tr": law, "stiction_ratio_tr": RATIO}) as p:
        r = p.run(2.0, 1e-3, ["rel_rate_tr", "motor_torque_tr"],
                  inputs=lambda t: {"u_tr": ramp * t / tmax})
    moving = np.flatnonzero(r["rel_rate_tr"] != 0.0)
    assert moving.size, "never broke away"
    at = r["motor_torque_tr"][moving[0]]
    assert fs <= at <= fs + 2 * ramp * 1e-3, f"broke away at {at:.1f} N.m, Fs = {fs}"
    assert np.all(r["rel_rate_tr"][: moving[0]] == 0.0)  # true sticking below it


def test_stribeck_dip_in_steady_sliding(d):
    """Steady sliding friction follows Fc + (Fs - Fc) exp(-(v/vs)^2): below the breakaway
    level already at small speed, falling with speed, at Fc well above vs."""
    vs = np.radians(d["stribeck_velocity_tr_dps"])
    law = {"friction_law_tr": 1, "stiction_ratio_tr": RATIO}
    levels = []
    for x in (0.2, 0.7, 1.5, 5.0):
        r = speed_loop(law, x * vs)
        v, f = r["rel_rate_tr"].mean(), -r["friction_torque_tr"].mean()
        assert v == pytest.approx(x * vs, rel=1e-6)
        assert f == pytest.approx(stribeck(d, v), rel=1e-6)
        levels.append(f)
    fs, tc = RATIO * d["friction_tr_nm"], d["friction_tr_nm"]
    assert levels[0] < fs - 0.01 * (fs - tc)  # sliding friction at 0.2 vs below breakaway
    assert all(a > b for a, b in zip(levels, levels[1:], strict=False))  # the dip
    assert levels[-1] == pytest.approx(tc, rel=1e-6)  # Coulomb level above vs


def test_stribeck_with_equal_levels_is_the_coulomb_law(turret_fmu2):
    """Law 1 with Fs = Fc goes through the general friction path and must reproduce the
    default Coulomb law bit for bit on a bumpy slalom with a moving command."""
    runs = []
    for law in (0, 1):
        with PlantRunner(2, {"terrain": 1, "path": 1, "speed_kmh": 20.0,
                             "friction_law_el": law, "friction_law_tr": law}) as p:
            runs.append(p.run(2.0, 1e-3, ["gyro_el", "rel_rate_tr", "friction_torque_el"],
                              inputs=lambda t: {"u_el": 0.3 * np.sin(7 * t),
                                                "u_tr": 0.15 * np.sin(3 * t)}))
    for name in ("gyro_el", "rel_rate_tr", "friction_torque_el"):
        np.testing.assert_array_equal(runs[1][name], runs[0][name], err_msg=name)
    assert np.any(runs[0]["rel_rate_tr"] == 0.0) and np.any(runs[0]["rel_rate_tr"] != 0.0)


# ------------------------------------------------------------------ LuGre


def test_lugre_presliding_displacement_is_small_finite_and_reversible(d):
    """A torque well below breakaway moves the axis by about F/sigma0 (the bristles),
    without gross sliding, and most of it comes back when the torque is taken away."""
    tc, tmax, s0 = d["friction_tr_nm"], d["max_torque_tr_nm"], d["lugre_sigma0_tr"]
    f = 0.2 * tc
    params = {**TR, "friction_law_tr": 2, "stiction_ratio_tr": RATIO}
    with PlantRunner(2, params) as p:  # quasi-static: ramp up, hold, ramp down, hold
        up = p.run(2.0, 1e-3, ["rel_angle_tr", "rel_rate_tr"],
                   inputs=lambda t: {"u_tr": f / tmax * min(t, 1.0)})
        t0 = p.time
        down = p.run(2.0, 1e-3, ["rel_angle_tr", "rel_rate_tr"],
                     inputs=lambda t: {"u_tr": f / tmax * max(0.0, 1.0 - (t - t0))})
    held = up["rel_angle_tr"][-1]
    assert held == pytest.approx(f / s0, rel=0.15)
    assert abs(up["rel_rate_tr"][-1]) < 1e-9  # at rest, not creeping
    assert np.max(np.abs(up["rel_angle_tr"])) < 1.5 * f / s0  # no gross sliding
    assert abs(down["rel_angle_tr"][-1]) < 0.25 * held  # reversible, up to LuGre's hysteresis
    # the Coulomb law under the same torque: true sticking, no displacement at all
    with PlantRunner(2, {**params, "friction_law_tr": 0}) as p:
        stuck = p.run(2.0, 1e-3, ["rel_angle_tr"], inputs=lambda t: {"u_tr": f / tmax})
    assert np.all(stuck["rel_angle_tr"] == 0.0)


def test_lugre_steady_sliding_follows_the_stribeck_curve(d):
    vs = np.radians(d["stribeck_velocity_tr_dps"])
    for x in (0.5, 4.0):
        r = speed_loop({"friction_law_tr": 2, "stiction_ratio_tr": RATIO}, x * vs)
        v, f = r["rel_rate_tr"].mean(), -r["friction_torque_tr"].mean()
        assert f == pytest.approx(stribeck(d, v), rel=1e-3)


@pytest.mark.parametrize("sigma0", [1e3, 1e12])
def test_lugre_is_stable_for_any_bristle_stiffness(d, sigma0):
    """The bristle update is implicit: the stiffest and softest allowed sigma0, on the
    lightest allowed turret, slide and stop without blowing up."""
    params = {**TR, "friction_law_tr": 2, "lugre_sigma0_tr": sigma0, "lugre_sigma1_tr": 0.0,
              "j_tr_kgm2": 100.0, "inertia_scale_tr": 1.0}
    with PlantRunner(2, params) as p:
        tmax = p.get(["max_torque_tr_nm"])[0]
        r = p.run(1.0, 1e-3, ["rel_rate_tr", "friction_torque_tr"],
                  inputs=lambda t: {"u_tr": (2.0 if t < 0.5 else -0.5) * d["friction_tr_nm"]
                                    / tmax})
    assert np.all(np.isfinite(r["friction_torque_tr"]))
    assert np.max(np.abs(r["friction_torque_tr"])) < 1.05 * d["friction_tr_nm"] + 1.0
    assert r["rel_rate_tr"][500] > 1.0  # it did slide


# ------------------------------------------------------------------ ripple, asymmetry


def test_friction_ripple_has_the_set_period_and_amplitude(d):
    tc = d["friction_tr_nm"]
    with PlantRunner(2, {**TR, "friction_ripple_tr": 0.2,
                         "friction_ripple_period_tr_deg": 2.0}) as p:
        p.set("u_tr", 0.5)
        r = p.run(1.0, 1e-3, ["rel_angle_tr", "rel_rate_tr", "friction_torque_tr"])
    sliding = r["rel_rate_tr"] > 0.0
    angle, f = r["rel_angle_tr"][sliding], -r["friction_torque_tr"][sliding]
    assert np.ptp(angle) > np.radians(10.0)  # several periods

    def fit(period_deg: float) -> tuple[float, float]:
        """Amplitude of the sine of this period in f, and the residual."""
        w = 2 * np.pi / np.radians(period_deg)
        a = np.column_stack([np.ones_like(angle), np.sin(w * angle), np.cos(w * angle)])
        coef, res, *_ = np.linalg.lstsq(a, f, rcond=None)
        return float(np.hypot(coef[1], coef[2])), float(np.sqrt(res[0] / len(f)))

    amp, rms = fit(2.0)
    assert amp == pytest.approx(0.2 * tc, rel=0.05)
    assert rms < 0.05 * amp
    for other in (1.5, 2.6):
        assert fit(other)[0] < 0.3 * amp


def test_friction_asymmetry_scales_the_negative_direction(d):
    tc, tmax, j = d["friction_tr_nm"], d["max_torque_tr_nm"], d["j_tr_kgm2"]
    k = 1.5
    out = {}
    for sign in (1.0, -1.0):
        with PlantRunner(2, {**TR, "friction_asymmetry_tr": k, "stiction_ratio_tr": RATIO}) as p:
            # between the two breakaway levels: sticks one way, slides the other
            p.set("u_tr", sign * 1.2 * RATIO * tc / tmax)
            stick = p.run(0.1, 1e-3, ["rel_rate_tr"])["rel_rate_tr"]
            p.set("u_tr", sign * 0.5)
            r = p.run(0.2, 1e-3, ["rel_rate_tr", "friction_torque_tr"])
        out[sign] = (stick, r)
    assert np.all(out[1.0][0][1:] > 0.0)  # 1.2 Fs breaks away forwards
    assert np.all(out[-1.0][0] == 0.0)  # but not backwards, where Fs is 1.5 times higher
    assert out[1.0][1]["friction_torque_tr"][-1] == pytest.approx(-tc)
    assert out[-1.0][1]["friction_torque_tr"][-1] == pytest.approx(k * tc)
    acc = np.diff(out[-1.0][1]["rel_rate_tr"])[-1] / 1e-3
    assert acc == pytest.approx(-(0.5 * tmax - k * tc) / j, rel=1e-9)


# ------------------------------------------------------------------ drive: lag, backlash


def test_current_loop_lag_per_axis(d):
    """Per-axis time constants; the shared current_loop_tau_s applies where they are 0."""
    params = {**TR, "current_loop_tau_el_s": 0.02, "current_loop_tau_s": 0.005,
              "u_el": 0.5, "u_tr": 0.5, "friction_el_nm": 1e6}
    with PlantRunner(2, params) as p:
        r = p.run(0.2, 1e-3, ["motor_torque_el", "motor_torque_tr"])
    for name, tau, tmax in (("motor_torque_el", 0.02, d["max_torque_el_nm"]),
                            ("motor_torque_tr", 0.005, d["max_torque_tr_nm"])):
        t = np.arange(len(r[name])) * 1e-3
        np.testing.assert_allclose(r[name], 0.5 * tmax * (1 - np.exp(-t / tau)), rtol=1e-9,
                                   atol=1e-9 * tmax, err_msg=name)
    with PlantRunner(2, {**TR, "u_tr": 0.5}) as p:  # off by default: the step is immediate
        assert p.run(0.002, 1e-3, ["motor_torque_tr"])["motor_torque_tr"][1] == \
            0.5 * d["max_torque_tr_nm"]


def test_backlash_dead_zone(d):
    """Motor motion inside the dead band does not move the turret; past it, it does."""
    band = 1.0  # deg
    small = {**TR, "backlash_tr_deg": band}
    with PlantRunner(2, small) as p:  # zero-mean rate: the motor swings within the band
        r = p.run(1.0, 1e-3, ["rel_angle_tr", "motor_angle_tr"],
                  inputs=lambda t: {"u_tr": 0.01 * np.cos(2 * np.pi * 2 * t)})
    assert np.degrees(np.ptp(r["motor_angle_tr"])) > 0.05
    assert np.degrees(np.max(np.abs(r["motor_angle_tr"]))) < 0.5 * band
    assert np.all(r["rel_angle_tr"] == 0.0)
    with PlantRunner(2, small) as p:
        r = p.run(1.0, 1e-3, ["rel_angle_tr", "motor_angle_tr"], inputs=lambda t: {"u_tr": 0.2})
    first = np.flatnonzero(r["rel_angle_tr"] != 0.0)[0]
    assert np.degrees(r["motor_angle_tr"][first]) == pytest.approx(0.5 * band, abs=0.02)
    assert np.all(r["rel_angle_tr"][:first] == 0.0)
    gap = np.degrees(r["motor_angle_tr"][-1] - r["rel_angle_tr"][-1])
    assert gap == pytest.approx(0.5 * band, abs=1e-9)  # pushing on one flank
    # without backlash the motor side is the load side
    with PlantRunner(2, {**TR, "u_tr": 0.2}) as p:
        r = p.run(0.3, 1e-3, ["rel_angle_tr", "motor_angle_tr", "rel_rate_tr", "motor_rate_tr"])
    np.testing.assert_array_equal(r["motor_angle_tr"], r["rel_angle_tr"])
    np.testing.assert_array_equal(r["motor_rate_tr"], r["rel_rate_tr"])


def test_backlash_splits_gun_and_motor_under_the_balanced_unbalance(d):
    """Elevation: the drive torque equals the static unbalance, so motor and gun are pushed
    apart with equal and opposite torques until the dead band's flank stops them. The
    centre of inertia stays put: the gun drops by half the band times J_motor / J_el, the
    motor rises by the rest, and the pair then rests on the flank."""
    band = 0.4
    jm, j = d["motor_inertia_el_kgm2"], d["j_el_kgm2"]
    params = {"speed_kmh": 0.0, "backlash_el_deg": band, "friction_el_nm": 0.0,
              "viscous_el_nms": 0.0}
    hold = d["gun_mass_kg"] * 9.80665 * d["gun_cog_m"] / d["max_torque_el_nm"]
    with PlantRunner(2, {**params, "u_el": hold}) as p:
        r = p.run(2.0, 1e-3, ["rel_angle_el", "motor_angle_el", "rel_rate_el"])
    gun, motor = np.degrees(r["rel_angle_el"][-1]), np.degrees(r["motor_angle_el"][-1])
    assert motor - gun == pytest.approx(0.5 * band, abs=1e-9)
    assert gun == pytest.approx(-0.5 * band * jm / j, rel=0.02)
    assert abs(r["rel_rate_el"][-1]) < 1e-6
    # the same torque without backlash holds the gun still
    with PlantRunner(2, {**params, "backlash_el_deg": 0.0, "u_el": hold}) as p:
        assert np.max(np.abs(p.run(0.5, 1e-3, ["rel_angle_el"])["rel_angle_el"])) < 1e-9
