"""The five scenario cases: loadable, and their MATR in the documented order (Case 4 largest)."""

import numpy as np
import pytest

from auv_sim.cases import load_cases
from auv_sim.kinematics import AuvTruth, mean_absolute_speed, mean_absolute_turning_rate

DOCUMENTED_ORDER = ["case1", "case2", "case3", "case5", "case4"]  # increasing MATR (cases.yaml)


def _sampled_matr(case, t0=3.0, duration=1200.0):
    truth = AuvTruth(np.concatenate([[0, 0, -100.0], case.initial_velocity()]), case.profile, 0.0,
                     np.random.default_rng(0))
    velocities = [truth.state[3:]] + [truth.step(t)[3:] for t in np.arange(t0, duration + t0, t0)]
    return mean_absolute_turning_rate(np.array(velocities), t0), mean_absolute_speed(np.array(velocities))


def test_all_five_cases_load():
    assert sorted(load_cases()) == ["case1", "case2", "case3", "case4", "case5"]


def test_matr_in_documented_order_case4_largest():
    cases = load_cases()
    matr = {name: _sampled_matr(case)[0] for name, case in cases.items()}
    ordered = [matr[name] for name in DOCUMENTED_ORDER]
    assert ordered == sorted(ordered) and len(set(ordered)) == 5, matr
    assert max(matr, key=matr.get) == "case4"
    assert matr["case1"] == pytest.approx(0.0, abs=1e-12)
    # The sampled MATR agrees with the profile's time-weighted mean |turn rate|.
    for name, case in cases.items():
        assert matr[name] == pytest.approx(case.profile.mean_absolute_turn_rate(), rel=0.02, abs=1e-12)


def test_speed_is_about_two_metres_per_second():
    for case in load_cases().values():
        assert _sampled_matr(case)[1] == pytest.approx(2.0, rel=1e-9)


def test_bad_cases_file_is_refused(tmp_path):
    bad = tmp_path / "cases.yaml"
    bad.write_text("caseX:\n  heading: 0.0\n  segments: [[10.0, 0.1]]\n")
    with pytest.raises(ValueError, match="caseX"):
        load_cases(str(bad))
