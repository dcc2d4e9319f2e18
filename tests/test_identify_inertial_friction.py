"""test_identify_inertial_friction.py - `ccgen identify --inertial --friction` and `--plot` on issue 25's oracle plants.

The plants of tests/ident_plants.py, now run with a known joint friction in ccgen's compiled plant (the
experiment's [plant.friction] model: tau_f = b v + f_c tanh(v/eps), static = coulomb, eps = 0.01 rad/s), under
the nominal model's PD + gravity at 1 kHz with zero-order hold. The identified inertial file is judged, as in
test_identify_inertial.py, by the independent numpy model on the held-out trajectory; the identified friction
against the known one. The torque figure's data are checked against the identified file's compiled inverse
dynamics (another route than the regressor the fit used) and the nominal's.
"""
from __future__ import annotations

import tomllib

import numpy as np
import pytest

import ident_plants as ip
from helpers import ccgen

# the known friction, per joint: viscous (N m s/rad) and Coulomb (N m); on the RPDR's torques (RMS 1.8 and
# 0.85 N m, |qd| RMS 0.65 and 0.85 rad/s) they are 3-8% of u: the nominal-free fit misses them visibly
FRICTION = {"rpdr": (np.array([0.05, 0.03]), np.array([0.04, 0.06])),
            "delta": (np.array([0.05, 0.03, 0.04]), np.array([0.04, 0.06, 0.05]))}
TARGET = {"exact": 5e-4, "noisy": 5e-3}         # the validation targets
# friction recovered to: exact log 1% (measured 0.1%: what is left is the zero-phase filter's smearing of the
# velocity's kink at each reversal); noisy log 5% (measured <= 1.2%: 1% torque noise, the standard errors
# are 2-5% of the values, and 5% is about two of them)
FRICTION_RTOL = {"exact": 0.01, "noisy": 0.05}


def _setup(which: str, tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp(f"idfric_{which}")
    plant = ip.make_plant(which, d)
    runs = ip.make_runs(plant, ip.library(plant.toml, d), ip.library(plant.nominal, d), friction=FRICTION[which])
    return {"plant": plant, "dir": d, "paths": ip.write_logs(plant, d, runs=runs), "u_true": ip.true_torque(plant)}


@pytest.fixture(scope="module")
def rpdr(tmp_path_factory):
    return _setup("rpdr", tmp_path_factory)


@pytest.fixture(scope="module")
def delta(tmp_path_factory):
    return _setup("delta", tmp_path_factory)


def _identify(s, kind: str, name: str, *extra):
    out = s["dir"] / f"{name}.toml"
    r = ccgen("identify", s["paths"]["experiment"], "--data", s["paths"][kind], "--inertial", "--output", out,
              *extra, cwd=s["dir"], timeout=300)
    assert r.returncode == 0, r.stderr
    return r, out


def _check_friction(s, kind: str, r, out) -> float:
    """The friction file's numbers against the known ones; the identified file's validation error."""
    b, fc = FRICTION[s["plant"].which]
    fr = tomllib.loads((out.with_name(out.stem + "_friction.toml")).read_text(encoding="utf-8"))
    got = fr["plant"]["friction"]
    np.testing.assert_allclose(got["viscous"], b, rtol=FRICTION_RTOL[kind])
    np.testing.assert_allclose(got["coulomb"], fc, rtol=FRICTION_RTOL[kind])
    assert got["static"] == got["coulomb"]                      # static friction is not fitted: static = coulomb
    assert got["smoothing_velocity"] == 0.01                    # the experiment's eps, as the plant's
    assert all(0 < x < 0.2 * v for x, v in zip(fr["uncertainty"]["viscous_std"], got["viscous"]))
    for word in ("viscous", "coulomb", "+-", "friction"):
        assert word in r.stderr, (word, r.stderr)
    err = ip.validation_error(out, s["plant"], s["dir"], s["u_true"])
    print(f"\n{s['plant'].which} {kind} --friction: validation {err:.3g}; viscous {got['viscous']}, coulomb "
          f"{got['coulomb']} (true {b}, {fc})\n{r.stderr}")
    assert err <= TARGET[kind], err
    return err


def test_friction_recovered_exact_log(rpdr):
    """The exact log with friction: b and f_c recovered, the inertial validation error within the target; the
    friction file and the figure at their default names."""
    r, out = _identify(rpdr, "exact", "fr_exact", "--friction")
    _check_friction(rpdr, "exact", r, out)
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_friction_recovered_noisy_log_and_matters(rpdr):
    """The noisy log: b and f_c recovered within their noise, the target met; and WITHOUT --friction on the same
    logs the identified file is visibly worse (the friction is a real effect: the inertial parameters absorb
    what they can of it), by at least 5x on the exact log and 3x on the noisy one (measured 40x and 23x)."""
    r, out = _identify(rpdr, "noisy", "fr_noisy", "--friction", "--no-plot")
    err_noisy = _check_friction(rpdr, "noisy", r, out)
    assert not out.with_suffix(".png").exists()
    errs = {}
    for kind in ("exact", "noisy"):
        _, o = _identify(rpdr, kind, f"nofr_{kind}", "--no-plot")
        assert not o.with_name(o.stem + "_friction.toml").exists()
        errs[kind] = ip.validation_error(o, rpdr["plant"], rpdr["dir"], rpdr["u_true"])
    _, o = _identify(rpdr, "exact", "fr_exact2", "--friction", "--no-plot")
    err_exact = ip.validation_error(o, rpdr["plant"], rpdr["dir"], rpdr["u_true"])
    print(f"\nwithout --friction: {errs}; with: exact {err_exact:.3g}, noisy {err_noisy:.3g}")
    assert errs["exact"] > 5 * err_exact and errs["noisy"] > 3 * err_noisy
    assert errs["exact"] > TARGET["exact"]


@pytest.mark.slow
def test_friction_output_options_and_refusals(rpdr, tmp_path):
    """--friction-output names the file; it may not be an input or the other output; without --friction it
    is refused; nothing is written on a refusal."""
    s = rpdr
    fo = tmp_path / "f.toml"
    r, out = _identify(s, "exact", "named", "--friction", "--friction-output", fo, "--no-plot")
    assert tomllib.loads(fo.read_text())["plant"]["friction"]["viscous"]
    assert not out.with_name("named_friction.toml").exists()
    for extra, word in ((["--friction", "--friction-output", s["paths"]["exact"]], "--friction-output"),
                        (["--friction", "--friction-output", tmp_path / "o.toml"], "--output"),
                        (["--friction-output", tmp_path / "g.toml"], "needs --friction")):
        r = ccgen("identify", s["paths"]["experiment"], "--data", s["paths"]["exact"], "--inertial", "--output",
                  tmp_path / "o.toml", *extra, cwd=tmp_path)
        assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr, (extra, r.stderr)
        assert not (tmp_path / "o.toml").exists() and not (tmp_path / "g.toml").exists()
    r = ccgen("identify", s["paths"]["experiment"], "--data", s["paths"]["exact"], "--output", tmp_path / "o.toml",
              "--friction", cwd=tmp_path)          # the friction route: --friction would be ignored there
    assert r.returncode == 2 and "go with --inertial" in r.stderr and not (tmp_path / "o.toml").exists(), r.stderr


def test_torque_figure_data(rpdr):
    """The figure's data (InertialResult.torques, what report.plot_torques draws): the identified prediction
    equals the identified FILE's compiled inverse dynamics plus the identified friction at the same samples, the
    nominal prediction the nominal library's; the measured is the preprocessed u; the PNG is written."""
    from codegen.identification import inertial
    from codegen.spec import experiment as experiment_mod

    s = rpdr
    exp = experiment_mod.load(s["paths"]["experiment"])
    logs = [inertial.read_inertial_log(exp, s["paths"]["exact"])]
    nominal = ip.library(s["plant"].nominal, s["dir"])
    res = inertial.identify_inertial(exp, logs, lib=nominal, friction=True)
    out = s["dir"] / "api_identified.toml"
    out.write_text(res.text, encoding="utf-8")
    ident = ip.library(out, s["dir"])
    (tq,) = res.torques
    u_id, st = ident.inverse_dynamics(tq.q, tq.qd, tq.qdd)
    u_nom, st2 = nominal.inverse_dynamics(tq.q, tq.qd, tq.qdd)
    assert not np.any(st) and not np.any(st2)
    scale = float(np.max(np.abs(tq.measured)))
    # the nominal: Y pi_nominal against the compiled model (the regressor is exact: rounding, 1e-12 of max|u|)
    assert np.max(np.abs(tq.nominal - u_nom)) < 1e-12 * scale
    # the identified: its inertial part is the written file (full repr precision: rounding), the rest the
    # friction b qd + f_c s, s the smooth sign tanh(v/eps) filtered like u: recomputed here from the log with
    # scipy at the preprocessing's cutoff (rounding again; filtfilt's ringing takes |s| up to ~1.14)
    from scipy.signal import butter, sosfiltfilt
    fr, p = res.friction, res.prepared[0]
    sos = butter(4, p.cutoff_hz, fs=p.rate_hz, output="sos")
    v = np.gradient(sosfiltfilt(sos, logs[0].q, axis=0), 1 / p.rate_hz, axis=0)
    sign = sosfiltfilt(sos, np.tanh(v / 0.01), axis=0)[np.round(tq.t * p.rate_hz).astype(int)]
    rest = tq.identified - u_id - fr.viscous * tq.qd
    assert np.max(np.abs(rest - fr.coulomb * sign)) < 1e-9 * scale
    moving = np.abs(tq.qd) > 0.3       # well clear of a reversal (0.3 rad/s = 30 eps): the sign is the motion's
    assert np.all(np.sign(rest[moving]) == np.sign(tq.qd[moving]))
    assert np.max(np.abs(sign)) < 1.2   # Coulomb in magnitude, up to the filter's step overshoot (measured 1.14)
    # the measured: the fit's samples; the identified model leaves the exact-log residual
    assert tq.measured.shape == tq.identified.shape == (res.fit.samples, 2)
    assert res.consistent_relative_rms < 2e-3 and 0.15 < float(np.linalg.norm(tq.measured - tq.nominal)
                                                              / np.linalg.norm(tq.measured)) < 0.5
    png = s["dir"] / "fig.png"
    inertial.plot(res, exp, logs, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image
    assert matplotlib.image.imread(png).shape[0] > 100


def test_negative_friction_clipped_within_noise_else_refused():
    """inertial_friction.adjust: the friction that goes with the consistent base vector (R's coupling, by hand
    on a 3-parameter fit), a negative value within 3 standard errors written as 0 with a warning, one beyond
    refused with a message naming the joint."""
    from codegen.identification.inertial_fit import BaseFit
    from codegen.identification.inertial_friction import adjust
    from codegen.spec.errors import SpecError

    R = np.array([[2.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])     # b couples to the base parameter

    def fit(beta, std):
        return BaseFit(np.array(beta), np.array(std), np.eye(3), 1.0, np.ones(1), np.ones(1), 0.0, R, 10)

    # beta_c - beta_hat = 0.2 on the base parameter: b moves by -R_ff^-1 R_fb 0.2 = -0.5 x 0.2 = -0.1
    phi, est = adjust(fit([0.5, 0.2, 1.0], [0.01] * 3), np.array([1.2]), ["q1"], 0.01, 0.05)
    np.testing.assert_allclose(phi, [0.4, 0.2], rtol=1e-15)      # exact arithmetic but for rounding
    warned: list[str] = []
    phi, est = adjust(fit([0.1, -0.02, 1.0], [0.01] * 3), np.array([1.0]), ["q1"], 0.01, 0.05, warned.append)
    assert est.coulomb[0] == 0.0 and est.viscous[0] == 0.1 and est.clipped == ("coulomb q1",)
    assert "coulomb q1" in warned[0] and "written as 0" in warned[0]
    with pytest.raises(SpecError, match="viscous q1.*negative"):
        adjust(fit([-0.1, 0.2, 1.0], [0.01] * 3), np.array([1.0]), ["q1"], 0.01, 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["noisy"])      # the exact log's path is the RPDR's test; measured 4.8e-5 here
def test_friction_recovered_delta(delta, kind):
    """The Delta (34 base parameters, 3 joints) with friction: b and f_c recovered, the target met."""
    s = delta
    r, out = _identify(s, kind, f"fr_{kind}", "--friction", "--no-plot")
    _check_friction(s, kind, r, out)


def test_api_friction_equals_the_command(rpdr, tmp_path):
    """cg.identify_inertial(friction=True) is the command's route: the same identified file and friction file
    (up to the header naming the output), the same figure written, and friction_output refused without it."""
    import codegen as cg
    from codegen.spec.errors import SpecError
    r, out = _identify(rpdr, "exact", "cli_api", "--friction")
    exp = cg.load_experiment(rpdr["paths"]["experiment"])
    fr_api, png = tmp_path / "api_friction.toml", tmp_path / "api.png"
    res = cg.identify_inertial(exp, [rpdr["paths"]["exact"]], friction=True, friction_output=fr_api, plot=png)
    assert res.text == out.read_text(encoding="utf-8")
    api, cli = tomllib.loads(fr_api.read_text()), tomllib.loads(out.with_name("cli_api_friction.toml").read_text())
    assert api["plant"]["friction"] == cli["plant"]["friction"] and api["uncertainty"] == cli["uncertainty"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SpecError, match="friction_output needs friction"):
        cg.identify_inertial(exp, [rpdr["paths"]["exact"]], friction_output=tmp_path / "x.toml")
    with pytest.raises(SpecError):
        cg.identify_inertial(exp, [rpdr["paths"]["exact"]], friction=True, friction_output=rpdr["paths"]["exact"])
