"""Checks between a node's parameters (the IMM's per-model lists agreeing in length, each
along-course noise within its model's noise) are made before anything starts: foa run and
foa sweep refuse the config (runconfig.validate via the node module's check_parameters), and
foa replay refuses its estimator parameters, with the node's own message, before it writes an
output folder."""

import os
import subprocess

import pytest

from conftest import TEST_DOMAIN_ID
from foa_bringup import runconfig
from scenario import Scenario
from third_party_bag import write_bag

BAD = [
    (["estimator.imm_along_accel_noise_variances=[1e-5,1e-4]"], "one entry per model"),
    (["estimator.imm_along_accel_noise_variances=[0.0,0.0,0.0,0.0,2e-2]"], "<= its imm_accel_noise_variances"),
    (["estimator.imm_model_names=[a,b,c]"], "one entry per model"),
]


@pytest.mark.parametrize("overrides, message", BAD)
def test_run_config_refuses_mismatched_imm_lists_before_start(overrides, message):
    with pytest.raises(runconfig.ConfigError, match=message):
        runconfig.apply_overrides(runconfig.load(), overrides)


def test_a_four_model_imm_with_its_own_along_list_is_accepted():
    cfg = runconfig.apply_overrides(runconfig.load(), [
        "estimator.imm_model_names=[cv_steady,turn_left,turn_right,cv_manoeuvre]",
        "estimator.imm_accel_noise_variances=[1e-5,1e-4,1e-4,1e-2]",
        "estimator.imm_along_accel_noise_variances=[0.0,0.0,0.0,0.0]",
        "estimator.imm_mean_sojourn=[100.0,40.0,40.0,40.0]", "estimator.imm_turn_rate_noises=[0.0,5e-6,5e-6,0.0]",
        "estimator.imm_turn_rate_prior_means=[0.0,0.03,-0.03,0.0]"])
    assert len(cfg["nodes"]["estimator"]["imm_model_names"]) == 4


def test_foa_replay_refuses_mismatched_imm_lists_before_it_writes_anything(tmp_path):
    env = {**os.environ, "ROS_DOMAIN_ID": str(TEST_DOMAIN_ID), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    bag = tmp_path / "bag"
    write_bag(bag, Scenario(steps=10, seed=1, usv_pattern="orbit"), extra_topic=False)
    out = tmp_path / "out"
    proc = subprocess.run(["foa", "replay", str(bag), "--out", str(out), "--no-progress",
                           "-p", "estimator.imm_along_accel_noise_variances=[1e-5,1e-4]"],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "imm_along_accel_noise_variances needs one entry per model" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()
