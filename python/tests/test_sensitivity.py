"""tiltopt.sensitivity: the analyses of `tiltopt sensitivity`, as arrays."""
import numpy as np
import pytest

import tiltopt
from conftest import cli_error

SHORT = ["sim.duration=10", "sim.settle_time=5", "reference.type=line"]
K1 = "controller.attitude.k1[0]"


def test_ad_gradient_matches_differences_of_simulate():
    d = tiltopt.sensitivity(set=SHORT, params=[K1, "vehicle.mass"], metrics=["ise", "iae"],
                            sweeps=False, monte_carlo=False)
    assert d["params"] == [K1, "vehicle.mass"] and d["metrics"] == ["ise", "iae"]
    local = d["local"]
    assert local["ok"]
    assert local["gradient"].shape == (2, 2)
    # An independent central difference through tiltopt.simulate, h = 1e-4 relative: the
    # truncation error is O(h^2) ~ 1e-8 relative, the RK4 grid does not move with these keys.
    cfg = tiltopt.load_config(set=SHORT)
    for j, (key, value) in enumerate([(K1, 60.0), ("vehicle.mass", 0.429)]):
        h = 1e-4 * value
        up = tiltopt.simulate(cfg, set=[f"{key}={value + h}"], trajectory=False).summary
        down = tiltopt.simulate(cfg, set=[f"{key}={value - h}"], trajectory=False).summary
        for i, metric in enumerate(["ise", "iae"]):
            fd = (up[metric] - down[metric]) / (2 * h)
            assert local["gradient"][i, j] == pytest.approx(fd, rel=1e-4), (metric, key)
    assert local["eigenvalues"].shape == (2,)
    assert d["sweeps"] is None and d["monte_carlo"] is None


def test_sweeps_and_monte_carlo():
    d = tiltopt.sensitivity(set=SHORT, params=[K1], metrics=["sup_error"], local=False, points=5,
                            samples=6, seed=3, dists={"vehicle.mass": "normal_rel:0.05"}, jobs=2)
    assert d["local"] is None
    sweep = d["sweeps"][0]
    assert sweep["param"] == K1 and sweep["nominal"] == 60.0
    np.testing.assert_allclose(sweep["values"], [30, 45, 60, 75, 90])  # +-50 %, 5 points
    assert len(sweep["any"]) == 2
    mc = d["monte_carlo"]
    assert mc["keys"] == ["vehicle.mass"]
    assert mc["values"].shape == (6, 1) and mc["metrics"].shape == (6, 1)
    assert mc["ok"] + mc["diverged"] + mc["singular"] + mc["invalid"] == 6
    again = tiltopt.sensitivity(set=SHORT, params=[K1], metrics=["sup_error"], local=False,
                                sweeps=False, samples=6, seed=3,
                                dists=["vehicle.mass=normal_rel:0.05"], jobs=1)
    np.testing.assert_array_equal(again["monte_carlo"]["values"], mc["values"])  # seeded


def test_errors_are_the_clis():
    expected = cli_error("sensitivity", "--params", "vehicle.mas", "--out", "/nonexistent/x")
    with pytest.raises(ValueError) as e:
        tiltopt.sensitivity(params=["vehicle.mas"])
    assert str(e.value) == expected
    with pytest.raises(ValueError, match="^--dist: "):
        tiltopt.sensitivity(dists=["vehicle.mass=gamma:1"])
