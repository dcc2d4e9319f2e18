"""test_ident_oracle.py - issue 25's oracle: the plants' files are their independent models, the logs, the metric.

What is checked (tests/ident_plants.py describes the plants, logs and metric):
- tests/ident_models.py at the built-ins' parameters is numeric_rpdr / numeric_spatial (same physics, new code);
- each plant's mechanism file, compiled by ccgen, agrees with its independent model at random box states
  (D, C qd, g, u) to rounding: that is what makes the file the truth;
- the plants differ from the built-ins by 5 to 25% in every inertial parameter, plus the payload;
- the logs have `ccgen simulate`'s layout and today's log reader (codegen/identification/logs.py) reads them;
  stretches of the exact log re-integrated with the independent model land on the logged next state;
- the nominal model's validation error is in the issue's range (measured: RPDR 22%, Delta 24%), the true
  plant file's is rounding, and `ccgen eval` on the CLI gives the binding's torques.
"""
from __future__ import annotations

import csv
import math
import tomllib

import numpy as np
import pytest

import ident_models as im
import ident_plants as ip
import numeric_rpdr as nr
import numeric_spatial as ns
from helpers import ccgen

WHICH = ["rpdr", pytest.param("delta", marks=pytest.mark.slow)]


@pytest.fixture(scope="module", params=WHICH)
def setup(request, tmp_path_factory):
    """One plant: its file, compiled plant and nominal libraries, the logs and the true validation torque."""
    which = request.param
    d = tmp_path_factory.mktemp(f"ident_{which}")
    plant = ip.make_plant(which, d)
    lib, nom = ip.library(plant.toml, d), ip.library(plant.nominal, d)
    runs = ip.make_runs(plant, lib, nom)
    paths = ip.write_logs(plant, d, runs=runs)
    return {"plant": plant, "dir": d, "lib": lib, "nominal": nom, **runs, "paths": paths,
            "u_true": ip.true_torque(plant)}


def test_models_at_nominal_are_the_existing_oracles():
    """Same physics by another code path: rounding only (observed <= 3e-16 on entries of size ~0.1 to 2)."""
    rng = np.random.default_rng(3)
    rpdr, delta, oracle = im.RpdrModel(), im.DeltaModel(), ns.Spatial("delta")
    for _ in range(5):
        q = np.radians([rng.uniform(-30, 30), rng.uniform(120, 180)])
        qd = rng.uniform(-3, 3, 2)
        a, b = rpdr.model(q, qd), nr.reduced_model(q, qd)
        for k in ("D", "Cqd", "g"):
            np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-13)      # 1e-13: ~500 eps on O(1) entries
        q, qd = rng.uniform(-0.26, 0.79, 3), rng.uniform(-3, 3, 3)
        a, b = delta.model(q, qd), oracle.model(q, qd)
        for k in ("D", "Cqd", "g"):
            np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-13)      # as above


def test_perturbation_is_5_to_25_percent():
    """Every inertial number of each plant is 5-25% off the built-in's (before the payload); the Delta's
    inertias are physical (a triangle inequality with margin); the RPDR's com moved across its link too."""
    def off(a, b):
        return abs(a / b - 1.0)

    p, n0 = ip.perturbation("rpdr"), im.RPDR_NOMINAL
    ratios = [off(a, b) for a, b in zip(p.mass + p.inertia + p.motor, n0.mass + n0.inertia + n0.motor)]
    ratios += [off(c[0], c0[0]) for c, c0 in zip(p.com, n0.com)]
    ratios += [abs(c[1]) / c0[0] for c, c0 in zip(p.com, n0.com)]
    assert all(0.05 <= r <= 0.25 for r in ratios), ratios
    d, d0 = ip.perturbation("delta"), im.DELTA_NOMINAL
    ratios = [off(a, b) for a, b in zip(d.arm_mass + d.fore_mass + d.motor + (d.platform_mass,),
                                        d0.arm_mass + d0.fore_mass + d0.motor + (d0.platform_mass,))]
    ratios += [off(c[0], c0[0]) for c, c0 in zip(d.arm_com + d.fore_com, d0.arm_com + d0.fore_com)]
    assert all(0.05 <= r <= 0.25 for r in ratios), ratios
    rods = [im.rod_inertia(m, L)[1][1] for m, L in [(ns.DELTA["m_a"], ns.DELTA["L_a"])] * 3
            + [(ns.DELTA["m_f"], ns.DELTA["L_f"])] * 3]
    for inertia, j in zip(d.arm_inertia + d.fore_inertia, rods):
        ev = np.linalg.eigvalsh(np.array(inertia))            # ascending: (eps j, then f j, f j)
        assert ev[0] > 0 and ev[0] + ev[1] > ev[2], ev
        assert 0.05 <= ev[0] / j <= 0.25 and all(0.05 <= abs(e / j - 1) <= 0.25 for e in ev[1:]), ev / j
        assert np.max(np.abs(np.array(inertia) - np.diag(np.diag(inertia)))) > 1e-3 * j   # axes turned


def test_rpdr_file_folds_the_payload_into_link3(tmp_path):
    """The file's link3 is the exact combined body: mass m3 + mp and the com at the mass-weighted mean."""
    plant = ip.make_plant("rpdr", tmp_path)
    p = plant.model.p
    link3 = tomllib.loads(plant.toml.read_text())["link"][2]
    mp = ip.PAYLOAD_KG["rpdr"]
    assert link3["mass"] == pytest.approx(p.mass[2] + mp, rel=1e-15)              # a sum: rounding
    expect = (p.mass[2] * np.array(p.com[2]) + mp * np.array([nr.P.a3, 0.0])) / (p.mass[2] + mp)
    np.testing.assert_allclose(link3["com"], expect, rtol=1e-14)                  # a weighted mean: rounding


def test_plant_file_agrees_with_independent_model(setup):
    """The compiled file against the numpy model at 40 random box states: double rounding on two routes
    (observed <= 2.5e-15 relative); 1e-12 leaves room and still fails any wrong parameter (>= 1e-3)."""
    errs = ip.agreement(setup["plant"], setup["lib"])
    assert errs["status"] == 0
    for key in ("D", "Cqd", "g", "u"):
        assert errs[key] < 1e-12, (key, errs)


def test_nominal_differs_from_plant(setup):
    """A negative control for the agreement: the built-in's D or g at the same states are far off (> 1%)."""
    plant = setup["plant"]
    q, qd, qdd = ip.box_states(plant, 20, 9)
    u, _ = setup["nominal"].inverse_dynamics(q, qd, qdd)
    assert ip.relative_rms(u, ip.model_torque(plant, q, qd, qdd)) > 0.01


def test_logs_have_the_simulate_layout(setup):
    """Header t,q..,qd..,u..,status; 10001 rows at 1 ms; today's reader (codegen/identification/logs.py) takes them."""
    from codegen.identification.logs import read_log
    from codegen.runtime.trajectory import header
    plant, paths = setup["plant"], setup["paths"]
    n = plant.n
    for key in ("exact", "noisy"):
        with open(paths[key], newline="") as f:
            assert next(csv.reader(f)) == header(n)
        log = read_log(paths[key], n, 1.0 / ip.RATE_HZ)
        assert log.q.shape == (int(ip.DURATION_S * ip.RATE_HZ) + 1, n)
        run = setup[key]
        np.testing.assert_allclose(log.q, run.q, rtol=0, atol=0)                  # repr round-trips exactly
        np.testing.assert_allclose(log.u, run.u, rtol=0, atol=0)
    with open(paths["validation"], newline="") as f:
        assert next(csv.reader(f)) == ["t"] + [f"{c}{i + 1}" for c in ("q", "qd", "qdd") for i in range(n)]
    from codegen.spec.experiment import load
    exp = load(paths["experiment"])
    assert exp.encoder_counts == ip.ENCODER_COUNTS and math.isclose(exp.rate_hz, ip.RATE_HZ)


def test_bad_logs_are_refused_by_todays_reader(setup, tmp_path):
    """Each broken copy of the exact log makes codegen/identification/logs.py's reader raise a SpecError naming the
    file; the RPDR's log read as the Delta's (n = 3) is refused too (its u3 is missing)."""
    from codegen.identification.logs import read_log
    from codegen.spec.errors import SpecError
    n = setup["plant"].n
    for name, path in ip.bad_logs(setup["paths"]["exact"], tmp_path).items():
        with pytest.raises(SpecError, match=path.name):
            read_log(path, n, 1.0 / ip.RATE_HZ)
    with pytest.raises(SpecError):
        read_log(setup["paths"]["exact"], n + 1, 1.0 / ip.RATE_HZ)


def test_noisy_log_is_quantized_and_noisy(setup):
    """q on the 4096-count grid (to rounding of the multiple), within half a count of the truth; the torque
    noise 1% of each joint's RMS torque (sample std of 10001 draws: +-1.5% of itself at 2 sigma; 5% bound)."""
    run = setup["noisy"]
    res = 2 * math.pi / ip.ENCODER_COUNTS
    counts = run.q / res
    assert np.max(np.abs(counts - np.round(counts))) < 1e-9                       # 1e-9 counts: rounding of q/res
    assert np.max(np.abs(run.q - run.q_true)) <= res / 2 * (1 + 1e-9)
    level = np.std(run.u - run.u_applied, axis=0) / np.sqrt(np.mean(run.u_applied ** 2, axis=0))
    np.testing.assert_allclose(level, ip.TORQUE_NOISE, rtol=0.05)
    exact = setup["exact"]
    np.testing.assert_array_equal(exact.u, exact.u_applied)
    np.testing.assert_array_equal(exact.q, exact.q_true)


def test_runs_stay_in_the_box_and_track(setup):
    """The references fill 80% of the box and the plant (wrong controller model) stays inside it."""
    plant = setup["plant"]
    lo, hi = np.array(plant.box).T
    t = setup["exact"].t
    for ms in (ip.reference(plant), ip.validation_reference(plant)):
        q, _, _ = ms(t)
        assert np.all(q >= lo) and np.all(q <= hi)
    for key in ("exact", "noisy"):
        q = setup[key].q_true
        assert np.all(q >= lo) and np.all(q <= hi), (key, np.degrees(q.min(0)), np.degrees(q.max(0)))


def test_log_is_the_independent_plant(setup):
    """Four 1 ms stretches of the exact log re-integrated by numpy RK4 on the independent model from the logged
    state with the held u: the logged next state to 1e-12 (observed <= 1e-16: same RK4 steps on dynamics that
    agree to rounding); the nominal model, as a control, misses by > 1e-6 (a 20% model error over 1 ms)."""
    plant, log = setup["plant"], setup["exact"]
    ks = [0, 2500, 6000, 9998]
    assert ip.replay_error(plant, log, ks) < 1e-12
    wrong = ip.Plant(plant.which, plant.nominal, plant.toml,
                     im.RpdrModel() if plant.which == "rpdr" else im.DeltaModel(), plant.box)
    assert ip.replay_error(wrong, log, ks[:1]) > 1e-6


def test_validation_metric(setup):
    """The true plant's file scores rounding (< 1e-12: u agrees to ~1e-15 relative); the nominal built-in
    scores in the issue's 5-30% (its stated 20-30%, measured 22% RPDR, 24% Delta)."""
    plant, d, u_true = setup["plant"], setup["dir"], setup["u_true"]
    assert ip.validation_error(plant.toml, plant, d, u_true) < 1e-12
    nominal = ip.validation_error(plant.nominal, plant, d, u_true)
    print(f"\n{plant.which}: nominal validation error {nominal:.4f}")
    assert 0.05 <= nominal <= 0.30


def test_cli_eval_gives_the_binding_torque(setup):
    """`ccgen eval PLANT.toml --input validation.csv` gives the binding's u (the metric's route), to the
    CSV's 17-digit round trip (< 1e-14 relative)."""
    plant, d = setup["plant"], setup["dir"]
    out = d / "eval_out.csv"
    r = ccgen("eval", plant.toml, "--input", setup["paths"]["validation"], "--output", out, cwd=d)
    assert r.returncode == 0, r.stderr
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    u_cli = np.array([[float(row[f"u{i + 1}"]) for i in range(plant.n)] for row in rows])
    _, q, qd, qdd = ip.validation_samples(plant)
    u_lib, _ = setup["lib"].inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(u_cli, u_lib, rtol=0, atol=1e-14 * np.max(np.abs(u_lib)))


def test_exact_log_supports_the_target(setup):
    """With the true model, the exact log filtered at 20 Hz (filtfilt, central differences, u aligned by half a
    sample) leaves a residual under 1e-4 (measured 5.4e-6 RPDR, 3.4e-6 Delta: 10x under the issue's 0.05%); without
    the half-sample alignment the zero-order hold's T/2 lag alone leaves over 3e-4 (measured 1.4e-3, 5.9e-4)."""
    lib, log = setup["lib"], setup["exact"]
    assert ip.residual_floor(lib, log) < 1e-4
    assert ip.residual_floor(lib, log, half_sample=False) > 3e-4


def test_noisy_log_floor(setup):
    """The noisy log's per-sample floor at 10 Hz with the true model: under 1% (measured 0.43%, 0.42%: the
    encoder's quantization differentiated twice), above the exact log's (the noise is really there)."""
    lib = setup["lib"]
    floor = ip.residual_floor(lib, setup["noisy"], cutoff_hz=10.0)
    assert 10 * ip.residual_floor(lib, setup["exact"], cutoff_hz=10.0) < floor < 0.01


@pytest.mark.parametrize("which", ["rpdr", "delta"])
def test_reference_regressor(which, tmp_path):
    """ident_refit's regressor (differences of the independent model in pi, which u is linear in) times the
    plant's pi is the plant's u (1e-12 relative: the differences' rounding, observed 1e-14), and its rank on
    150 random box states is the base parameter count with a clear gap: RPDR 11 of 18 (m1, m2 have zero
    columns), Delta 34 of 64. Independent numbers for the `reg` part's base parameters."""
    import ident_refit as rf
    plant = ip.make_plant(which, tmp_path)
    q, qd, qdd = ip.box_states(plant, 150, 11)
    Y = rf.regressor(which, q, qd, qdd)
    pi = rf.standard(which, plant.model.p)
    assert len(rf.parameter_names(which)) == pi.size == Y.shape[2]
    u = ip.model_torque(plant, q[:10], qd[:10], qdd[:10])
    assert np.max(np.abs(Y[:10] @ pi - u)) < 1e-12 * np.max(np.abs(u))
    A = Y.reshape(-1, pi.size)
    norms = np.linalg.norm(A, axis=0)
    keep = norms > 1e-12 * norms.max()                 # a zero column: rounding of the differences only
    s = np.linalg.svd(A[:, keep] / norms[keep], compute_uv=False)
    rank = {"rpdr": 11, "delta": 34}[which]
    assert s[rank - 1] > 1e-3 * s[0] and s[rank] < 1e-10 * s[0], s / s[0]   # the gap: 6e-3 down to 3e-13


@pytest.mark.slow
def test_reference_fit_meets_the_issue_targets(setup):
    """A plain least squares (the independent regressor, change from the nominal by the pseudo-inverse) on the
    logs scores, on the validation trajectory: exact log under 5e-5 (measured 2.6e-6 RPDR, 2.2e-6 Delta) and
    noisy log at 10 Hz under 5e-3 (measured 2.2e-4, 3.5e-4): the logs allow the issue's 0.05% and 0.5%."""
    import ident_refit as rf
    plant, u_true = setup["plant"], setup["u_true"]
    pi, _ = rf.reference_fit(plant, setup["exact"], cutoff_hz=20.0)
    assert rf.validation_error_pi(plant, pi, u_true, every=5) < 5e-5
    pi, _ = rf.reference_fit(plant, setup["noisy"], cutoff_hz=10.0)
    assert rf.validation_error_pi(plant, pi, u_true, every=5) < 5e-3
