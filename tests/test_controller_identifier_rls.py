"""The identifier's training rules (``ident_algorithm``) in closed loop on known plants.

Axes written here (explicit Euler at 1 kHz, Coulomb friction with sticking, viscous 200 N m s):
traverse-like (J 25000 kg m^2, 40 kN m, friction 4 kN m) under fixed gains Kp 9.5, Ki 0.47 (the
tuner's traverse gains on the built-in plant) and elevation-like (J 3400 kg m^2, 10 kN m,
friction 1 kN m, Kp 3.8, Ki 0.5); stab mode, two-tone hull rate (the disturbance) and gyro
noise. Their linearisation ``Tmax / (J s + c)`` is known, so the identified model is compared
at the loop's crossover (:func:`cosim.analysis.model_fit.crossover_fit`): RLS reaches it within
10 % in 60 s, the LMS of eq. 3.31 and the NLMS do not (docs/controller.md reading 16). Then RLS
against batch least squares on the same regressors, and the chosen option on the built-in plant.
"""

from pathlib import Path

import numpy as np
import pytest

from controller import AxisParams, MultiAxisController
from controller.estimators import rls_init, rls_update
from cosim.analysis.model_fit import crossover_fit
from cosim.freqresp import documented_model

DT = 1e-3
BV = 200.0
YS = 0.05  # ident_y_scale
#: axis: (J, Tmax, Coulomb friction, Kp, Ki)
PLANTS = {"traverse": (25000.0, 4e4, 4000.0, 9.5, 0.47),
          "elevation": (3400.0, 1e4, 1000.0, 3.8, 0.5)}
ROOT = Path(__file__).resolve().parent.parent


class Axis:
    """Rate axis with Coulomb friction and sticking (explicit Euler)."""

    def __init__(self, j, tmax, fc):
        self.w = 0.0
        self.j, self.tmax, self.fc = j, tmax, fc

    def step(self, u, h, h_next):
        j, tmax, fc = self.j, self.tmax, self.fc
        rel = self.w - h
        if abs(rel) < 1e-9:
            need = j * (h_next - h) / DT - tmax * u
            if abs(need) <= fc:
                self.w = h_next
                return
            tf = fc * np.sign(need)
        else:
            tf = -fc * np.sign(rel) - BV * rel
        w_new = self.w + DT / j * (tmax * u + tf)
        if rel != 0 and np.sign(w_new - h_next) != np.sign(rel):
            w_new = h_next
        self.w = w_new


def hull(t):
    return 0.06 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * np.sin(2 * np.pi * 1.7 * t)


def run(algorithm, axis="traverse", seconds=60.0, log=None):
    """Relative error of the identified response at the crossover, every 10 s.

    ``log`` (a list) receives the identifier's regressor rows and targets when given.
    """
    j, tmax, fc, kp, ki = PLANTS[axis]
    preset = AxisParams.traverse if axis == "traverse" else AxisParams.elevation
    p = preset(tuner_enabled=False, pid_kp=kp, pid_ki=ki, friction_enabled=False,
               unbalance_enabled=False, ident_algorithm=algorithm)
    c = MultiAxisController({axis: p}, dt=DT, seed=0)
    names = c.signal_names[axis]
    i0 = names.index("arx_a0")
    r = p.ident_order
    g_ref = documented_model(j, tmax, BV, DT)[1]
    ax = Axis(j, tmax, fc)
    rng = np.random.default_rng(0)
    meas = np.zeros((1, 5))
    rel_err = []
    for k in range(int(round(seconds / DT))):
        t = k * DT
        h = hull(t)
        meas[0] = (0.0, ax.w + 1e-4 * rng.standard_normal(), ax.w - h, 0.0, h)
        u = c.step(meas)
        if log is not None:
            sig = c.signals[0]
            log.append((sig[names.index("u")], meas[0, 1], meas[0, 2],
                        sig[names.index("ident_training")]))
        ax.step(u[0], h, hull(t + DT))
        if (k + 1) % 10000 == 0:
            w = c.signals[0][i0:]
            fit = crossover_fit(w[:r + 1], w[r + 1:2 * r + 1], kp, ki, 0.0, DT, g_ref,
                                y_scale=YS)
            rel_err.append(fit.rel_err)
    assert c.signals[0][names.index("health_flags")] == 0
    return np.array(rel_err)


@pytest.fixture(scope="module")
def errors():
    return {alg: run(alg) for alg in ("lms", "nlms", "rls")}


def test_rls_reaches_the_plant_at_crossover_within_60_s(errors):
    e = errors["rls"]
    assert np.all(e[1:] < 0.10), e  # from 20 s on, and at 60 s


def test_rls_reaches_the_elevation_like_plant_within_60_s():
    e = run("rls", "elevation")
    assert np.all(e[1:] < 0.10), e


def test_lms_of_3_31_does_not_converge_in_60_s(errors):
    """The same data, the thesis' rule: the model is nowhere near the plant at crossover."""
    assert errors["lms"][-1] > 0.5, errors["lms"]


def test_nlms_stays_bounded_but_is_as_slow_as_lms(errors):
    """Normalising the step does not fix the conditioning: documented, not a cure."""
    e = errors["nlms"]
    assert np.all(np.isfinite(e)) and e[-1] > 0.5, e


def test_rls_equals_batch_least_squares_on_the_same_data():
    """Without forgetting, RLS from P0 = diag(p0, p0_high on the taps beyond first order) is
    the ridge solution (Q'Q + P0^-1)^-1 Q'y on the samples it trained on; replayed through the
    kernel on the closed-loop regressors."""
    log = []
    run("lms", "traverse", seconds=20.0, log=log)
    u, y, rel, train = (np.array(c) for c in zip(*log, strict=True))
    r, n, p0, p0_high = 10, 22, 1e4, 1.0
    y = y / YS
    ks = np.arange(r + 1, len(y))
    q = np.column_stack([u[ks - 1 - i] for i in range(r + 1)]
                        + [-y[ks - 1 - i] for i in range(r)] + [np.sign(rel[ks - 1])])
    m = train[ks] > 0.5
    pm = np.zeros(n * n)
    rls_init(pm, r, p0, p0_high)
    w = np.zeros(n)
    sq, pq = np.zeros(n), np.zeros(n)
    for row, target in zip(q[m], y[ks][m], strict=True):
        assert rls_update(w, pm, sq, pq, row[:r + 1], -row[r + 1:2 * r + 1], r,
                          target - row @ w, 1.0, 1e12, 1e6, row[-1], 1)
    qm = q[m]
    prior = np.full(n, p0)
    prior[np.r_[1:r + 1, r + 2:2 * r + 1]] = p0_high
    batch = np.linalg.solve(qm.T @ qm + np.diag(1.0 / prior), qm.T @ y[ks][m])
    np.testing.assert_allclose(w, batch, rtol=1e-6, atol=1e-9 * np.abs(batch).max())


@pytest.mark.parametrize("axis, example", [("elevation", "elevation_apg_friction.toml"),
                                           ("traverse", "traverse_sinus_friction.toml")])
def test_rls_on_the_built_in_plant_within_10_percent_at_60_s(axis, example, tmp_path):
    from cosim import config, scenario
    from cosim.analysis.model_fit import fit_along
    from cosim.analysis.report import documented_for_run
    from cosim.analysis.run import axis_data
    from cosim.recording import load_run

    sc = config.load(ROOT / "examples" / example,
                     [f'controller.{axis}.ident.algorithm="rls"', "recording.every=10"],
                     stop_time=60.0)
    assert scenario.run(sc, tmp_path / "run", progress=False, plots=False).exit_code == 0
    run_ = load_run(tmp_path / "run")
    _, g_ref = documented_for_run(run_, axis)
    fa = fit_along(axis_data(run_, axis), g_ref, every_s=5.0)
    assert fa["rel_err"][-1] < 0.10, fa["rel_err"]
    assert fa["t_converged"] <= 60.0, fa["rel_err"]


@pytest.mark.slow
def test_rls_within_10_percent_on_the_lugre_traverse_at_10_kmh(tmp_path):
    """The cell that misses with the uniform prior (LuGre 10 %, sinus track 10 km/h: -22 %,
    -37 deg at 60 s; smooth reversals leave the taps beyond first order undetermined by the
    data), with the ridge ``ident_rls_p0_high = 1`` on those taps."""
    from cosim import config, scenario
    from cosim.analysis.model_fit import fit_along
    from cosim.analysis.report import documented_for_run
    from cosim.analysis.run import axis_data
    from cosim.recording import load_run

    sets = ["plant.parameters.friction_law_tr=2", "plant.parameters.friction_tr_nm=4000",
            'controller.traverse.ident.algorithm="rls"',
            "controller.traverse.ident.rls_p0_high=1", "recording.every=10"]
    sc = config.load(ROOT / "examples" / "traverse_sinus_friction.toml", sets, stop_time=60.0)
    assert scenario.run(sc, tmp_path / "run", progress=False, plots=False).exit_code == 0
    run_ = load_run(tmp_path / "run")
    _, g_ref = documented_for_run(run_, "traverse")
    fa = fit_along(axis_data(run_, "traverse"), g_ref, every_s=5.0)
    assert np.all(fa["rel_err"][2:] < 0.10), fa["rel_err"]


def test_rls_covariance_is_bounded_without_excitation():
    """Regressor zero for a long time: forgetting would wind the covariance up; the trace bound
    holds it, and the weights do not move."""
    r = 2
    n = 2 * r + 2
    pm = np.zeros(n * n)
    rls_init(pm, r, 100.0)
    w = np.zeros(n)
    q, pq = np.zeros(n), np.zeros(n)
    uh, yh = np.zeros(r + 1), np.zeros(r)
    for _ in range(200000):
        assert rls_update(w, pm, q, pq, uh, yh, r, 0.0, 0.999, 1e4, 1e6, 0.0, 1)
    assert np.trace(pm.reshape(n, n)) <= 1e4 / 0.999 + 1e-6
    assert np.all(w == 0.0)


def test_rls_recovers_an_arx_model_from_white_input():
    r = 2
    n = 2 * r + 2
    a_true, b_true = np.array([0.05, 0.02, 0.0]), np.array([-1.5, 0.56])
    pm = np.zeros(n * n)
    rls_init(pm, r, 1e8)
    w = np.zeros(n)
    q, pq = np.zeros(n), np.zeros(n)
    uh, yh = np.zeros(r + 1), np.zeros(r)
    rng = np.random.default_rng(1)
    for _ in range(5000):
        y = a_true @ uh - b_true @ yh
        err = y - (w[:r + 1] @ uh - w[r + 1:2 * r + 1] @ yh)
        rls_update(w, pm, q, pq, uh, yh, r, err, 0.999, 1e12, 1e6, 0.0, 0)
        uh = np.r_[rng.standard_normal(), uh[:-1]]
        yh = np.r_[y, yh[:-1]]
    np.testing.assert_allclose(w[:2 * r + 1], np.r_[a_true, b_true], atol=1e-3)


def test_algorithm_choice_is_validated():
    with pytest.raises(ValueError, match="ident_algorithm"):
        AxisParams.elevation(ident_algorithm="kalman")
