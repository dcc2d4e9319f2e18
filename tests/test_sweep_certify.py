"""test_sweep_certify.py - the --certify columns: β per run against `ccgen certify`, and once per distinct plant."""
from __future__ import annotations

import json
import math

import pytest

from codegen.sweep import certify as sweep_certify
from codegen.spec import sweep
from codegen.spec.errors import SpecError
from helpers import ROOT, ccgen

pytestmark = pytest.mark.slow       # each distinct plant is a branch-and-bound bound (about 1 s)


def load(tmp_path, body: str, experiment: str = "paper"):
    path = tmp_path / "s.toml"
    path.write_text(f'experiment = "{experiment}"\n' + body, encoding="utf-8")
    return sweep.load(path)


def cli_certify(cwd, experiment, *extra) -> dict:
    run = ccgen("certify", experiment, "--json", "--trials", "0", *extra, cwd=cwd)
    assert run.returncode in (0, 1), run.stderr
    return json.loads(run.stdout)


@pytest.fixture(autouse=True)
def fresh_cache():
    sweep_certify.clear()
    yield
    sweep_certify.clear()


def test_nominal_beta_is_what_ccgen_certify_reports(tmp_path):
    s = load(tmp_path, '[grid]\n"controller.kp" = [5.0, 10.0]\n[random]\nsamples = 2\nseed = 3\n'
                       '"plant.friction.coulomb" = [0.0, 0.1]\n')
    got = sweep_certify.certify(s, sweep.points(s))
    ref = cli_certify(tmp_path, str(ROOT / "experiments" / "paper.toml"))     # its own process and call path
    assert ref["route"] == "interval" and ref["certified"] is True and ref["kp_min"] == 10.0
    assert sorted(got) == [0, 1, 2, 3]
    for run, row in got.items():
        assert row["beta"] == ref["beta_upper"]       # the same deterministic bound: equal to the last bit
        assert row["certified"] is (sweep.point(s, run).values["controller.kp"][0] > ref["beta_upper"])
    assert [got[r]["certified"] for r in range(4)] == [False, False, True, True]


def test_beta_computed_once_per_distinct_plant(tmp_path, monkeypatch):
    calls = []
    real = sweep_certify.plant_certificate

    def counting(mech, plant, region):
        calls.append(dict(plant))
        return real(mech, plant, region)

    monkeypatch.setattr(sweep_certify, "plant_certificate", counting)
    s = load(tmp_path, '[grid]\n"controller.kp" = [5.0, 10.0, 20.0]\n"scale.mass" = [1.0, 2.0]\n'
                       '[random]\nsamples = 3\nseed = 1\n"controller.kv" = [0.3, 0.7]\n')
    got = sweep_certify.certify(s, sweep.points(s))
    assert len(got) == 18 and sorted(c["scale.mass"] for c in calls) == [1.0, 2.0]
    again = sweep_certify.certify(s, sweep.points(s, 5, 11))      # another chunk, same process: no new bound
    assert len(calls) == 2 and again == {r: got[r] for r in range(5, 11)}
    st = sweep_certify.stats()
    assert st["sets"] == 2 and st["seconds"] > 0 and st["seconds_per_set"] == st["seconds"] / 2
    # g is linear in the masses with the coms kept: scaling every mass by 2 doubles ∂g/∂q and so the bound;
    # a power of two scales every double exactly, so the branch-and-bound takes the same boxes
    one = {sweep.point(s, r).values["scale.mass"]: got[r]["beta"] for r in got}
    assert one[2.0] == 2 * one[1.0]
    for r, row in got.items():
        kp = sweep.point(s, r).values["controller.kp"][0]
        assert row["certified"] is (kp > row["beta"])


def test_perturbed_link_mass_matches_certify_on_an_edited_mechanism_file(tmp_path):
    """The plant of `link.link2.mass = 0.3` against `ccgen certify` of the RPDR file with that mass written in."""
    text = (ROOT / "codegen" / "mechanisms" / "rpdr.toml").read_text(encoding="utf-8")
    assert text.count("mass = 0.2352") == 1          # link2's mass in the shipped file
    (tmp_path / "heavy.toml").write_text(text.replace('name = "rpdr"', 'name = "rpdr_heavy"', 1)
                                         .replace("mass = 0.2352", "mass = 0.3"), encoding="utf-8")
    paper = (ROOT / "experiments" / "paper.toml").read_text(encoding="utf-8")
    lines = ['mechanism = "heavy.toml"' if ln.startswith("mechanism") else ln for ln in paper.splitlines()]
    (tmp_path / "exp.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    ref = cli_certify(tmp_path, "exp.toml", "--region=-30,30,120,180")
    s = load(tmp_path, '[grid]\n"link.link2.mass" = [0.3]\n')
    got = sweep_certify.certify(s, sweep.points(s))
    nominal = cli_certify(tmp_path, str(ROOT / "experiments" / "paper.toml"))["beta_upper"]
    assert got[0]["beta"] == ref["beta_upper"] and got[0]["beta"] > nominal     # heavier link2: larger β
    assert got[0]["certified"] is ref["certified"]


def test_sampled_route_never_certifies(tmp_path):
    s = load(tmp_path, '[grid]\n"controller.kp" = [20.0]\n', experiment="delta")
    got = sweep_certify.certify(s, sweep.points(s))
    # `ccgen certify` proves the Delta by its own interval route now (interval_delta.py); a sweep's plants keep
    # the sampled route, so its reference is the sampled route's report (certify_sampled) on the nominal plant
    from codegen.certification import certify as cert
    from codegen.pipeline import library_for
    from codegen.spec import experiment
    exp = experiment.load(str(ROOT / "experiments" / "delta.toml"))
    region_deg = cert.default_region("delta")
    ref = cert.certify_sampled(exp, library_for(exp.mech), cert.region_si(exp.mech, region_deg), region_deg,
                               "the test's reference", 0, 1, None, 0.0)
    assert ref["route"] == "sampled" and ref["status"] == "holds_on_samples" and ref["certified"] is False
    assert got[0]["beta"] == ref["beta_estimate"] and got[0]["certified"] is False   # evidence, not a proof
    assert math.isfinite(got[0]["beta"]) and 20.0 > got[0]["beta"]
    # a perturbed plant: g from the compiled plant's run-time parameters (n + 1 forward dynamics per point)
    p = load(tmp_path, '[grid]\n"scale.mass" = [1.0, 2.0]\n', experiment="delta")
    pert = sweep_certify.certify(p, sweep.points(p))
    # scale 1 is the nominal plant by another route: g agrees with the compiled g to ~1e-15 N m, which the
    # central difference (h = 1e-5) turns into ~1e-10 N m/rad on a β of ~1.8: 1e-8 relative is ample
    assert pert[0]["beta"] == pytest.approx(ref["beta_estimate"], rel=1e-8)
    # every mass doubled, coms kept: g and so ∂g/∂q double (to the same differencing error)
    assert pert[1]["beta"] == pytest.approx(2 * pert[0]["beta"], rel=1e-8)
    assert pert[0]["certified"] is False and pert[1]["certified"] is False


def test_region_of_the_wrong_size_is_refused(tmp_path):
    s = load(tmp_path, '[grid]\n"controller.kp" = [20.0]\n', experiment="paper")
    with pytest.raises(SpecError, match="needs 4 numbers"):
        sweep_certify.certify(s, sweep.points(s), region_deg=(-30.0, 30.0))
