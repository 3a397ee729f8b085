"""Physics of the TurretPlant FMU (thesis 4.1): suspension, friction, unbalance, terrain."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch
from scipy.stats import norm

from cosim.fmi.runner import PlantRunner

G = 9.80665
STILL = {"speed_kmh": 0.0}


def start_values(runner: PlantRunner) -> dict[str, float]:
    """Start values of all parameters, from the model description (never hard-coded)."""
    return {
        v.name: float(v.start)
        for v in runner.md.modelVariables
        if v.causality in ("parameter", "input") and v.start is not None
    }


@pytest.fixture(scope="module")
def defaults(turret_fmu2) -> dict[str, float]:
    with PlantRunner(2, fmu=turret_fmu2) as p:
        return start_values(p)


def peak_frequency(x: np.ndarray, dt: float) -> float:
    """Frequency of the largest spectral peak (Hann window, 32x zero padding, parabolic fit)."""
    x = x - x.mean()
    n = 32 * len(x)
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), n))
    k = int(np.argmax(spec[1:])) + 1
    a, b, c = np.log(spec[k - 1 : k + 2])
    k_frac = k + 0.5 * (a - c) / (a - 2 * b + c)
    return k_frac / (n * dt)


def two_mass_frequency(m1: float, m2: float, k1: float, k2: float) -> float:
    """Lower natural frequency (Hz) of mass m1 on spring k1 on mass m2 on spring k2 to ground."""
    m = np.diag([m1, m2])
    k = np.array([[k1, -k1], [-k1, k1 + k2]])
    w2 = np.linalg.eigvals(np.linalg.solve(m, k)).real
    return float(np.sqrt(w2.min()) / (2 * np.pi))


def sprung_mass(p: dict[str, float]) -> float:
    return p["vehicle_mass_kg"] - 14 * p["wheel_mass_kg"]


UNDAMPED = {"damper_nspm": 0.0, "ground_damping_nspm": 0.0, **STILL}


# ------------------------------------------------------------------ suspension


def test_static_sag_matches_mass_and_stiffness(defaults):
    """Dropped from 3 cm above equilibrium, the hull settles m g / k below its unloaded height."""
    with PlantRunner(2, {"initial_bounce_m": 0.03, **STILL}) as p:
        r = p.run(8.0, 5e-3, ["hull_sag", "hull_bounce", "hull_pitch"])
    ms, mw = sprung_mass(defaults), defaults["wheel_mass_kg"]
    expected = ms * G / (14 * defaults["spring_rate_npm"]) + (ms + 14 * mw) * G / (
        14 * defaults["ground_stiffness_npm"]
    )
    assert r["hull_sag"][0] == pytest.approx(expected - 0.03, rel=1e-9)
    assert r["hull_sag"][-1] == pytest.approx(expected, rel=2e-3)
    assert abs(r["hull_bounce"][-1]) < 1e-4
    # dampers on stations 1-3 and 6-7 only: the drop couples a little into pitch, then decays
    assert abs(r["hull_pitch"][-1]) < 1e-5 < np.max(np.abs(r["hull_pitch"]))


def test_free_bounce_frequency_matches_the_parameters(defaults):
    with PlantRunner(2, {"initial_bounce_m": 0.005, **UNDAMPED}) as p:
        r = p.run(20.0, 2e-3, ["hull_bounce"])
    measured = peak_frequency(r["hull_bounce"], 2e-3)
    ms, mw = sprung_mass(defaults), defaults["wheel_mass_kg"]
    expected = two_mass_frequency(ms, 14 * mw, 14 * defaults["spring_rate_npm"],
                                  14 * defaults["ground_stiffness_npm"])
    assert measured == pytest.approx(expected, rel=0.05)
    assert 1.0 < measured < 1.2  # Leopard 1 class: about 1.1 Hz


def test_free_pitch_frequency_matches_the_parameters(defaults):
    with PlantRunner(2, {"initial_pitch_deg": 0.15, **UNDAMPED}) as p:
        r = p.run(20.0, 2e-3, ["hull_pitch", "wheels_in_contact"])
    assert r["wheels_in_contact"].min() == 14  # stays linear: no wheel lifts
    measured = peak_frequency(r["hull_pitch"], 2e-3)
    sx2 = 2 * 28 * defaults["wheel_spacing_m"] ** 2  # sum of x_i^2 over both sides
    expected = two_mass_frequency(
        defaults["hull_pitch_inertia_kgm2"], defaults["wheel_mass_kg"] * sx2,
        defaults["spring_rate_npm"] * sx2, defaults["ground_stiffness_npm"] * sx2,
    )
    assert measured == pytest.approx(expected, rel=0.05)
    assert 0.7 < measured < 0.9


def test_undamped_energy_is_conserved_over_10_s():
    """Tolerance: 1 % of the initial excess energy (semi-implicit Euler keeps it bounded)."""
    with PlantRunner(2, {"initial_bounce_m": 0.005, "initial_pitch_deg": 0.05,
                         "initial_roll_deg": 0.05, **UNDAMPED}) as p:
        r = p.run(10.0, 2e-3, ["hull_energy", "hull_bounce"])
    e = r["hull_energy"]
    assert e[0] > 10.0
    assert np.max(np.abs(e - e[0])) < 0.01 * e[0]
    assert np.max(np.abs(r["hull_bounce"][-2500:])) > 0.004  # still oscillating: undamped


def test_damping_dissipates_energy():
    with PlantRunner(2, {"initial_bounce_m": 0.005, **STILL}) as p:
        r = p.run(5.0, 5e-3, ["hull_energy"])
    assert r["hull_energy"][-1] < 0.05 * r["hull_energy"][0]


def test_wheels_lift_off_and_the_ground_never_pulls():
    """Tall bumps at speed throw wheels off the ground; the model stays finite."""
    with PlantRunner(2, {"terrain": 1, "apg_height_m": 0.3, "apg_length_m": 0.6,
                         "speed_kmh": 40.0}) as p:
        r = p.run(4.0, 1e-3, ["wheels_in_contact", "hull_bounce", "hull_pitch_rate"])
    assert r["wheels_in_contact"].min() < 14
    assert np.all(np.isfinite(r["hull_pitch_rate"]))
    assert np.max(np.abs(r["hull_bounce"])) < 0.5


# ------------------------------------------------------------------ friction


AXES = {
    "el": {"gun_cog_m": 0.0, "viscous_el_nms": 0.0},
    "tr": {"viscous_tr_nms": 0.0},
}


@pytest.mark.parametrize("axis", ["el", "tr"])
def test_friction_sticks_below_breakaway_and_slips_above(defaults, axis):
    tc, tmax = defaults[f"friction_{axis}_nm"], defaults[f"max_torque_{axis}_nm"]
    j = defaults[f"j_{axis}_kgm2"]
    with PlantRunner(2, {**AXES[axis], **STILL}) as p:
        p.set(f"u_{axis}", 0.9 * tc / tmax)
        stuck = p.run(0.5, 1e-3, [f"rel_rate_{axis}", f"rel_angle_{axis}",
                                  f"friction_torque_{axis}"])
        assert np.all(stuck[f"rel_rate_{axis}"] == 0.0)
        assert np.all(stuck[f"rel_angle_{axis}"] == stuck[f"rel_angle_{axis}"][0])
        assert stuck[f"friction_torque_{axis}"][-1] == pytest.approx(-0.9 * tc, rel=1e-9)
        torque = 2.0 * tc
        p.set(f"u_{axis}", torque / tmax)
        slip = p.run(0.2, 1e-3, [f"rel_rate_{axis}", f"friction_torque_{axis}"])
    accel = np.diff(slip[f"rel_rate_{axis}"]) / 1e-3
    np.testing.assert_allclose(accel, (torque - tc) / j, rtol=1e-9)
    assert slip[f"friction_torque_{axis}"][-1] == pytest.approx(-tc, rel=1e-12)


def test_breakaway_torque_above_coulomb_with_stiction_ratio(defaults):
    tc, tmax = defaults["friction_el_nm"], defaults["max_torque_el_nm"]
    with PlantRunner(2, {**AXES["el"], "stiction_ratio_el": 1.5, **STILL}) as p:
        p.set("u_el", 1.3 * tc / tmax)  # above Coulomb, below breakaway: stays stuck
        r = p.run(0.2, 1e-3, ["rel_rate_el"])
        assert np.all(r["rel_rate_el"] == 0.0)
        p.set("u_el", 1.6 * tc / tmax)  # breaks away, then slips against the Coulomb level
        r = p.run(0.2, 1e-3, ["rel_rate_el"])
    np.testing.assert_allclose(np.diff(r["rel_rate_el"]) / 1e-3, 0.6 * tc / defaults["j_el_kgm2"],
                               rtol=1e-9)


def test_friction_scale_input_changes_the_level_mid_run(defaults):
    tc, tmax = defaults["friction_tr_nm"], defaults["max_torque_tr_nm"]
    with PlantRunner(2, {**AXES["tr"], **STILL}) as p:
        p.set("u_tr", 0.8 * tc / tmax)
        assert np.all(p.run(0.1, 1e-3, ["rel_rate_tr"])["rel_rate_tr"] == 0.0)
        p.set("friction_scale_tr", 0.5)  # friction -50 %: now the torque exceeds it
        r = p.run(0.1, 1e-3, ["rel_rate_tr", "friction_torque_tr"])
    assert r["rel_rate_tr"][-1] > 0.0
    assert r["friction_torque_tr"][-1] == pytest.approx(-0.5 * tc)


def test_inertia_scale_input_scales_the_acceleration(defaults):
    tc, tmax, j = (defaults["friction_el_nm"], defaults["max_torque_el_nm"],
                   defaults["j_el_kgm2"])
    with PlantRunner(2, {**AXES["el"], **STILL, "inertia_scale_el": 4.0}) as p:
        p.set("u_el", 0.5)
        r = p.run(0.05, 1e-3, ["rel_rate_el"])
    np.testing.assert_allclose(np.diff(r["rel_rate_el"])[1:] / 1e-3,
                               (0.5 * tmax - tc) / (4.0 * j), rtol=1e-9)


def test_high_friction_drags_the_gun_with_the_hull():
    """With friction far above every torque the gun sticks to the hull over bumps."""
    with PlantRunner(2, {"terrain": 1, "friction_el_nm": 1e6, "friction_tr_nm": 1e6}) as p:
        r = p.run(4.0, 1e-3, ["rel_rate_el", "gyro_el", "hull_rate_el", "hull_pitch_rate"])
    assert np.all(r["rel_rate_el"] == 0.0)
    assert np.max(np.abs(r["hull_pitch_rate"])) > 0.02  # the hull does move
    np.testing.assert_array_equal(r["gyro_el"], r["hull_rate_el"])


# ------------------------------------------------------------------ unbalance, stops, drive


def test_unbalance_makes_the_gun_fall_at_mgl_over_j(defaults):
    m, l_cog, j = defaults["gun_mass_kg"], defaults["gun_cog_m"], defaults["j_el_kgm2"]
    tmax = defaults["max_torque_el_nm"]
    free = {"friction_el_nm": 0.0, "viscous_el_nms": 0.0, **STILL}
    with PlantRunner(2, free) as p:
        r = p.run(0.02, 1e-3, ["rel_rate_el", "unbalance_torque_el", "accel_el"])
    assert r["accel_el"][0] == pytest.approx(G)
    assert r["unbalance_torque_el"][0] == pytest.approx(-m * G * l_cog)
    np.testing.assert_allclose(np.diff(r["rel_rate_el"]) / 1e-3, -m * G * l_cog / j, rtol=1e-6)
    with PlantRunner(2, {**free, "u_el": m * G * l_cog / tmax}) as p:
        r = p.run(1.0, 1e-3, ["rel_rate_el", "rel_angle_el", "motor_torque_el"])
    assert r["motor_torque_el"][-1] == pytest.approx(m * G * l_cog)
    assert np.max(np.abs(r["rel_rate_el"])) < 1e-12
    assert np.max(np.abs(r["rel_angle_el"])) < 1e-12


def test_unbalance_torque_follows_the_trunnion_acceleration(defaults):
    """On bumps the torque is -m l a_perp with a_perp varying around g."""
    with PlantRunner(2, {"terrain": 1, "speed_kmh": 20.0}) as p:
        r = p.run(4.0, 1e-3, ["accel_el", "unbalance_torque_el"])
    ml = defaults["gun_mass_kg"] * defaults["gun_cog_m"]
    np.testing.assert_allclose(r["unbalance_torque_el"], -ml * r["accel_el"], rtol=1e-12)
    assert r["accel_el"].max() - r["accel_el"].min() > 1.0


def test_elevation_stops_hold_the_gun_within_limits(defaults):
    with PlantRunner(2, {**STILL, "u_el": 1.0}) as p:
        up = p.run(2.0, 1e-3, ["rel_angle_el"])
        p.set("u_el", -1.0)
        down = p.run(2.0, 1e-3, ["rel_angle_el"])
    hi, lo = np.radians(defaults["elevation_max_deg"]), np.radians(defaults["elevation_min_deg"])
    assert up["rel_angle_el"][-1] == pytest.approx(hi, abs=np.radians(0.1))
    assert down["rel_angle_el"][-1] == pytest.approx(lo, abs=np.radians(0.1))
    # full-speed impacts on the stiff stops overshoot by less than 1.5 deg and come to rest
    assert up["rel_angle_el"].max() < hi + np.radians(1.5)
    assert down["rel_angle_el"].min() > lo - np.radians(1.5)


def test_command_saturates_and_current_loop_lags(defaults):
    tmax = defaults["max_torque_tr_nm"]
    with PlantRunner(2, {**STILL, "current_loop_tau_s": 0.01, "u_tr": 3.0}) as p:
        r = p.run(0.1, 1e-3, ["motor_torque_tr"])
    k = int(round(0.01 / 1e-3))
    assert r["motor_torque_tr"][k] == pytest.approx((1 - np.exp(-1)) * tmax, rel=1e-6)
    assert r["motor_torque_tr"][-1] == pytest.approx(tmax, rel=1e-4)
    assert r["motor_torque_tr"].max() <= tmax


def test_traverse_gyro_sees_the_slalom_yaw_rate(defaults):
    v = 10.0 / 3.6
    with PlantRunner(2, {"path": 1, "u_tr": 0.0, "friction_tr_nm": 1e6}) as p:
        r = p.run(30.0, 5e-3, ["hull_yaw_rate", "hull_rate_tr", "gyro_tr", "rel_rate_tr"])
    amp = np.radians(defaults["path_heading_amp_deg"]) * 2 * np.pi / defaults[
        "path_wavelength_m"] * v
    assert np.max(np.abs(r["hull_yaw_rate"])) == pytest.approx(amp, rel=1e-3)
    np.testing.assert_array_equal(r["gyro_tr"], r["hull_rate_tr"])  # stuck turret
    assert np.all(r["rel_rate_tr"] == 0.0)


def test_turret_stays_inertially_still_without_friction(defaults):
    """No friction, no torque: the turret keeps its inertial heading while the hull yaws."""
    with PlantRunner(2, {"path": 1, "friction_tr_nm": 0.0, "viscous_tr_nms": 0.0}) as p:
        r = p.run(10.0, 5e-3, ["gyro_tr", "hull_yaw_rate", "rel_rate_tr"])
    assert np.max(np.abs(r["hull_yaw_rate"])) > 0.05
    assert np.max(np.abs(r["gyro_tr"] - r["gyro_tr"][0])) < 1e-12  # inertial rate conserved
    np.testing.assert_allclose(r["rel_rate_tr"], r["gyro_tr"][0] - r["hull_yaw_rate"], atol=1e-12)


# ------------------------------------------------------------------ terrain


ISO = {"terrain": 3, "terrain_start_m": 0.0, "speed_kmh": 180.0}


def iso_profile(seed: int, iso_class: int = 4) -> tuple[np.ndarray, float]:
    """One full period of the left profile, sampled every 5 cm (the table spacing)."""
    with PlantRunner(2, {**ISO, "seed": seed, "iso_class": iso_class}) as p:
        p.run(0.2, 1e-3, [])  # past the 5 m ramp-in (10 m)
        r = p.run(32768e-3, 1e-3, ["terrain_left", "terrain_right", "distance"])
    dx = float(np.median(np.diff(r["distance"])))
    return np.stack([r["terrain_left"], r["terrain_right"]]), dx


def test_iso8608_profile_has_the_class_psd():
    """Welch PSD within 25 % of G_d(n0) (n/n0)^-2 (class D: 1024e-6 m^3) in octave bands
    from 0.02 to 2.5 cycle/m."""
    z, dx = iso_profile(seed=3, iso_class=4)
    assert dx == pytest.approx(0.05, rel=1e-9)
    gd0 = 1024e-6
    for track in z:
        f, pxx = welch(track, fs=1 / dx, nperseg=8192)
        f, pxx = f[1:], pxx[1:]
        expected = gd0 * (f / 0.1) ** -2.0
        for lo in 0.02 * 2.0 ** np.arange(7):
            band = (f >= lo) & (f < 2 * lo)
            ratio = np.mean(pxx[band]) / np.mean(expected[band])
            assert 0.75 < ratio < 1.25, f"band {lo:.3f}-{2 * lo:.3f} cycle/m: ratio {ratio:.2f}"


def test_iso8608_same_seed_same_profile_other_seed_other_profile():
    a, _ = iso_profile(seed=7)
    b, _ = iso_profile(seed=7)
    c, _ = iso_profile(seed=8)
    np.testing.assert_array_equal(a, b)
    assert abs(np.corrcoef(a[0], c[0])[0, 1]) < 0.3
    assert abs(np.corrcoef(a[0], a[1])[0, 1]) < 0.3  # left and right are independent


def test_apg_course_geometry(defaults):
    with PlantRunner(2, {"terrain": 1, "terrain_start_m": 0.0, "speed_kmh": 36.0}) as p:
        p.run(0.6, 1e-3, [])  # past the ramp-in
        r = p.run(2.0, 1e-3, ["terrain_left", "distance"])
    z, x = r["terrain_left"], r["distance"]
    assert z.max() == pytest.approx(defaults["apg_height_m"], rel=1e-3)
    bumps = (z > 0).astype(int)
    starts = x[1:][np.diff(bumps) == 1]
    np.testing.assert_allclose(np.diff(starts), defaults["apg_spacing_m"], atol=0.011)
    assert np.mean(z > 0) == pytest.approx(defaults["apg_length_m"] / defaults["apg_spacing_m"],
                                           abs=0.01)


def test_apg_jitter_varies_the_gaps_within_bounds_by_seed(defaults):
    spacing, jitter = defaults["apg_spacing_m"], 0.4

    def gaps(seed: int) -> np.ndarray:
        with PlantRunner(2, {"terrain": 1, "terrain_start_m": 0.0, "speed_kmh": 72.0,
                             "apg_spacing_jitter": jitter, "seed": seed}) as p:
            p.run(0.3, 1e-3, [])
            r = p.run(10.0, 1e-3, ["terrain_left", "distance"])
        rising = np.diff((r["terrain_left"] > 0).astype(int)) == 1
        return np.diff(r["distance"][1:][rising])

    a, b, c = gaps(1), gaps(1), gaps(2)
    assert len(a) > 30
    assert a.min() >= spacing * (1 - jitter) - 0.03
    assert a.max() <= spacing * (1 + jitter) + 0.03
    assert np.std(a) > 0.1 * spacing  # not periodic any more
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:10], c[:10])


def test_sinus_track_amplitude_and_phase(defaults):
    with PlantRunner(2, {"terrain": 2, "terrain_start_m": 0.0, "speed_kmh": 36.0}) as p:
        p.run(0.6, 1e-3, [])
        r = p.run(3.0, 1e-3, ["terrain_left", "terrain_right", "distance"])
    a = defaults["sinus_amplitude_m"]
    assert r["terrain_left"].max() == pytest.approx(a, rel=1e-3)
    lam, phase = defaults["sinus_wavelength_m"], np.radians(defaults["sinus_phase_lr_deg"])
    model = a * np.sin(2 * np.pi * r["distance"] / lam - phase)
    np.testing.assert_allclose(r["terrain_right"], model, atol=2e-4)


def test_speed_input_changes_mid_run():
    with PlantRunner(2, {"speed_kmh": 10.0}) as p:
        p.run(1.0, 1e-3, [])
        p.set("speed_kmh", 30.0)
        r = p.run(1.0, 1e-3, ["distance"])
    assert r["distance"][-1] == pytest.approx(10 / 3.6 + 30 / 3.6, rel=1e-9)


# ------------------------------------------------------------------ sensors


def test_gyro_noise_has_the_given_sigma_and_bound_and_follows_the_seed():
    noisy = {"gyro_noise_sigma_dps": 0.14, "gyro_noise_max_dps": 0.3, "seed": 5,
             "friction_el_nm": 1e6, **STILL}
    runs = []
    for seed in (5, 5, 6):
        with PlantRunner(2, {**noisy, "seed": seed}) as p:
            runs.append(p.run(5.0, 1e-3, ["gyro_el", "gyro_tr", "rel_rate_el"])["gyro_el"][1:])
    sigma = np.std(runs[0])
    c = 0.3 / 0.14  # clipping at c sigma: var = P(|x|<c) - 2 c phi(c) + c^2 P(|x|>c)
    tail = 2 * norm.sf(c)
    clipped = np.sqrt(1 - tail - 2 * c * norm.pdf(c) + c * c * tail)
    assert np.degrees(sigma) == pytest.approx(0.14 * clipped, rel=0.05)
    assert np.degrees(np.max(np.abs(runs[0]))) <= 0.3 + 1e-12
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_gyro_quantization_and_dac_bits():
    with PlantRunner(2, {"gyro_quantum_dps": 0.01, "dac_bits": 12, "terrain": 1}) as p:
        p.set("u_el", 0.123456)
        r = p.run(2.0, 1e-3, ["gyro_el", "motor_torque_el"])
        tmax = start_values(p)["max_torque_el_nm"]
    steps = np.degrees(r["gyro_el"]) / 0.01
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    q = 2.0 / 4096
    assert r["motor_torque_el"][-1] / tmax == pytest.approx(round(0.123456 / q) * q, rel=1e-12)
