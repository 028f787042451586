"""The calibrated USV disturbance in the closed loop: with disturbance_model velocity and
sigma_s_a^2 = 0.02 (the default stays literal: docs/simulator.md) the USV commands' MAS and MATR (eqs. 23-24)
reproduce the figures docs/simulator.md documents (scripts/usv_disturbance_stats.py, 300 s
fast-path runs, seeds 0-2), and the literal form of eq. 3 is still selectable and still turns
the LinearFollow USV about twice as much.

Tolerances: MATR within 0.008 rad/s and MAS within 0.04 m/s of the documented seed means.
The runs are seeded and reproduce the documented figures exactly on one machine; the
tolerance (about one seed sd of a cell's MATR, 0.001-0.008 rad/s over seeds 0-2) allows the
closed loop's other parts some drift, and still separates the velocity form from the literal
one (0.0565 against 0.1095 rad/s for LinearFollow in case 1) and from no disturbance at all
(0.0369).
"""

import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "scripts"))
from usv_disturbance_stats import one_run  # noqa: E402

SEEDS = (0, 1, 2)
DURATION = 300.0
MATR_TOLERANCE = 0.008   # [rad/s]
MAS_TOLERANCE = 0.04     # [m/s]
# (case, mode, disturbance_model): (MAS [m/s], MATR [rad/s]) documented in docs/simulator.md
DOCUMENTED = {
    ("case1", "linear_follow", "velocity"): (2.2635, 0.0552),
    ("case2", "optimized", "velocity"): (2.3524, 0.0665),
    ("case1", "linear_follow", "literal"): (2.2303, 0.1092),
}


def seed_means(case, mode, model, variance=0.02):
    runs = [one_run((case, mode, model, variance, seed, DURATION))[1] for seed in SEEDS]
    return sum(r["mas"] for r in runs) / len(runs), sum(r["matr"] for r in runs) / len(runs)


def test_the_default_is_the_literal_form():
    # docs/simulator.md: velocity is calibrated closer to the paper's MATR, but the estimate
    # diverges far more often with it; literal stays the default until that is fixed.
    from usv_sim.node import PARAMS

    defaults = {p.name: p.default for p in PARAMS}
    assert defaults["disturbance_model"] == "literal"
    assert defaults["accel_noise_variance"] == 0.02


@pytest.mark.parametrize("case, mode, model", list(DOCUMENTED))
def test_closed_loop_reproduces_the_documented_mas_and_matr(case, mode, model):
    mas, matr = seed_means(case, mode, model)
    documented_mas, documented_matr = DOCUMENTED[(case, mode, model)]
    assert abs(matr - documented_matr) <= MATR_TOLERANCE, (matr, documented_matr)
    assert abs(mas - documented_mas) <= MAS_TOLERANCE, (mas, documented_mas)


def test_disturbance_model_takes_only_the_two_forms():
    from foa_common.params import ParameterError
    from usv_sim.node import PARAMS

    spec = {p.name: p for p in PARAMS}["disturbance_model"]
    for name in ("velocity", "literal"):
        spec.check(name)
    with pytest.raises(ParameterError):
        spec.check("heading")
