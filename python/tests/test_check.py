"""tiltopt.check: the dict of `tiltopt check --json`, plus the failed conditions."""
import json

import tiltopt
from conftest import PAPER, run_cli


def test_printed_gains_fail_38_on_roll_and_pitch():
    report = tiltopt.check(PAPER / "printed_gains.yaml")
    # The paper's K_P1..3 = diag(1,1,1), diag(10,10,1), diag(50,50,1): (38) k1 k2 - k3 =
    # 1*10 - 50 < 0 on roll and pitch, 1*1 - 1 = 0 (not > 0) on yaw (README).
    assert report["all_hold"] is False
    assert "(38) k1*k2 - k3 > 0 on roll" in report["failed"]
    assert "(38) k1*k2 - k3 > 0 on pitch" in report["failed"]
    roll = next(a for a in report["axes"] if a["axis"] == "roll")
    assert roll["coefficients"] == [1.0, 1.0, 10.0, 50.0]


def test_equals_the_clis_json():
    for name in ["printed_gains.yaml", "line_continuous_T2_modified.yaml"]:
        expected = json.loads(run_cli("check", PAPER / name, "--json").stdout)
        report = tiltopt.check(PAPER / name)
        assert report == expected
        assert (report["failed"] == []) == report["all_hold"]


def test_default_gains_hold():
    assert tiltopt.check(set=["gait.type=cat_trot_continuous"])["all_hold"] is True
