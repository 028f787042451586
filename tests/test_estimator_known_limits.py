"""What the estimator still gets wrong, kept as strict expected failures so that a fix shows:

- A zig-zag USV beside a straight AUV at 60 m, with 1.5 m / 0.05 m/s GPS noise (the second
  independent generator, tests/reviewer_bags.py, seed 1): the posterior along the track is a
  long curved valley (over any 40-FOA batch the truth and a state ~100 m ahead fit equally well),
  the filter follows the valley ahead of the AUV and its linearised covariance stays narrow
  (std 3-7 m): the truth is outside its 3 sigma for the whole second half. Neither the batch
  check, nor adding the batch's other optima as modes, nor widening the covariance towards them
  fixed it without breaking the good geometries (tried in this session).
"""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from foa_bringup.direct_replay import replay_direct

GENERATOR = pathlib.Path(__file__).resolve().parent / "reviewer_bags.py"


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="zig-zag valley: over-confident covariance (see module docstring)")
def test_zigzag_beside_straight_auv_covariance_covers_the_truth(tmp_path, ros_context):
    bag = tmp_path / "zz"
    subprocess.run([sys.executable, str(GENERATOR), "gen", str(bag), "--pattern", "zigzag", "--seed", "1"],
                   check=True, capture_output=True, timeout=120)
    meta = json.loads((tmp_path / "zz_truth.json").read_text())
    result = replay_direct(bag, {"datum": list(meta["datum"])}, context=ros_context)
    sys.path.insert(0, str(GENERATOR.parent))
    import reviewer_bags

    covered = []
    for e in result.estimates[len(result.estimates) // 2:]:
        t = e.header.stamp.sec + e.header.stamp.nanosec * 1e-9 - meta["epoch"]
        p, _ = reviewer_bags.auv(t)
        err = np.array([e.position.x, e.position.y]) - np.asarray(p)[:2]
        P = np.array(e.covariance).reshape(6, 6)[:2, :2]
        covered.append(err @ np.linalg.solve(P, err) <= 11.8)      # chi-square(2), 99.7 %
    assert np.mean(covered) >= 0.9, f"truth inside the 99.7 % ellipse for {np.mean(covered):.0%} of the second half"
