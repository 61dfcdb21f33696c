"""tiltopt.load_config, tiltopt.Config: attribute access, dicts, YAML, errors as the CLI's."""
import pickle

import numpy as np
import pytest

import tiltopt
from conftest import PAPER, cli_error, run_cli


def test_defaults_are_the_paper_values():
    cfg = tiltopt.Config()
    # Section 2 of the paper and configs/default.yaml.
    assert cfg.vehicle.mass == 0.429
    assert cfg.vehicle.arm_length == 0.1785
    np.testing.assert_array_equal(cfg.vehicle.inertia, [2.24e-3, 2.99e-3, 4.80e-3])
    assert cfg.gait.type == "fixed"
    assert cfg.gait.angles is None


def test_load_config_with_set_applies_overrides_in_order():
    cfg = tiltopt.load_config(PAPER / "line_fixed_modified.yaml",
                              set=["gait.type=cat_trot_continuous", "gait.period=1.5",
                                   "controller.attitude.k1[0]=50"])
    assert cfg.reference.type == "line"  # from the file
    assert cfg.gait.type == "cat_trot_continuous"
    assert cfg.gait.period == 1.5
    np.testing.assert_array_equal(cfg.controller.attitude.k1, [50, 60, 60])
    assert tiltopt.load_config(set={"gait.period": 3}).gait.period == 3.0


def test_attribute_assignment_changes_the_config():
    cfg = tiltopt.Config()
    cfg.gait.period = 1.5
    cfg.controller.attitude.k1[0] = 50  # a numpy view into the config
    cfg.controller.attitude.k2 = [1000, 1100, 1200]
    cfg.gait.angles = (0.1, 0.2, 0.3, 0.4)
    d = cfg.to_dict()
    assert d["gait"]["period"] == 1.5
    assert d["controller"]["attitude"]["k1"] == [50.0, 60.0, 60.0]
    assert d["controller"]["attitude"]["k2"] == [1000.0, 1100.0, 1200.0]
    assert d["gait"]["angles"] == [0.1, 0.2, 0.3, 0.4]
    with pytest.raises(ValueError):  # an optional vector is a read-only copy
        cfg.gait.angles[0] = 1.0
    cfg.gait.angles = None
    assert cfg.gait.angles is None


def test_a_section_outlives_its_config():
    attitude = tiltopt.Config().controller.attitude
    k1 = attitude.k1
    np.testing.assert_array_equal(k1, [60, 60, 60])
    assert attitude.path == "controller.attitude"


def test_dict_round_trip_and_yaml_equal_the_clis_config_yaml(tmp_path):
    cfg = tiltopt.load_config(PAPER / "circle_instant_T2_conventional.yaml")
    assert tiltopt.Config.from_dict(cfg.to_dict()) == cfg
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    # config.yaml written by the program for the same file: its resolved config.
    run_cli("simulate", PAPER / "circle_instant_T2_conventional.yaml", "--set", "sim.duration=1",
            "--set", "sim.settle_time=0", "--out", tmp_path)
    written = "".join(l for l in open(tmp_path / "config.yaml") if not l.startswith("#"))
    cfg.sim.duration = 1
    cfg.sim.settle_time = 0
    assert cfg.to_yaml() == written


def test_from_dict_partial_keeps_defaults_and_accepts_numpy():
    cfg = tiltopt.Config.from_dict({"gait": {"type": "cat_trot_instant", "period": np.float64(2.5)},
                                    "vehicle": {"inertia": np.array([1e-3, 2e-3, 3e-3])}})
    assert cfg.gait.type == "cat_trot_instant"
    assert cfg.gait.period == 2.5
    assert cfg.vehicle.mass == 0.429
    np.testing.assert_array_equal(cfg.vehicle.inertia, [1e-3, 2e-3, 3e-3])


def test_help_lists_every_key_with_its_doc():
    doc = tiltopt.Config.__doc__
    for key in ["vehicle.mass", "gait.period", "controller.attitude.k3", "sim.min_decoupling_margin",
                "output.interval"]:
        assert "  " + key + " = " in doc
    assert "K_f [N s^2/rad^2]" in doc
    assert "period" in dir(tiltopt.Config().gait)


@pytest.mark.parametrize("overrides", [
    ["vehicle.mas=0.5"],
    ["gait.type=trot"],
    ["controller.attitude.k1=[1,2]"],
    ["vehicle.mass=-1"],
    ["sim.settle_time=200"],
    ["controller.attitude.k1[5]=1"],
])
def test_errors_are_the_clis(overrides):
    args = [PAPER / "line_fixed_modified.yaml"]
    for o in overrides:
        args += ["--set", o]
    expected = cli_error("check", *args)
    with pytest.raises(ValueError) as e:
        tiltopt.load_config(PAPER / "line_fixed_modified.yaml", set=overrides)
    assert str(e.value) == expected


def test_file_errors_name_file_line_and_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle:\n  mass: 0.4\n  inertai: [1, 2, 3]\n")
    expected = cli_error("check", bad)
    assert expected == f"{bad}:3: key 'vehicle.inertai': unknown key 'vehicle.inertai'; did you mean 'vehicle.inertia'?"
    with pytest.raises(ValueError) as e:
        tiltopt.load_config(bad)
    assert str(e.value) == expected
    with pytest.raises(ValueError, match="cannot open config"):
        tiltopt.load_config(tmp_path / "missing.yaml")


def test_attribute_errors():
    cfg = tiltopt.Config()
    with pytest.raises(AttributeError, match="^unknown key 'gait.perod'; did you mean 'gait.period'"):
        cfg.gait.perod = 1
    with pytest.raises(AttributeError, match="did you mean 'gait.period'"):
        cfg.gait.perod
    with pytest.raises(ValueError, match="^key 'gait.type': expected one of fixed, "):
        cfg.gait.type = "trot"
    with pytest.raises(ValueError, match="^key 'vehicle.mass': expected a number"):
        cfg.vehicle.mass = "0.5"
    with pytest.raises(ValueError, match="expected true or false"):
        cfg.output.plot = 1
    assert cfg == tiltopt.Config()  # nothing changed by the rejected assignments


def test_impossible_values_are_rejected_when_used():
    cfg = tiltopt.Config()
    cfg.sim.settle_time = 150  # fine until duration is raised too...
    cfg.sim.duration = 200
    cfg.validate()
    cfg.vehicle.mass = -1
    with pytest.raises(ValueError) as e:
        tiltopt.simulate(cfg)
    assert str(e.value).startswith("key 'vehicle.mass': must be a positive")
    with pytest.raises(ValueError, match="unknown key 'vehical'"):
        tiltopt.Config.from_dict({"vehical": {"mass": 1}})
    with pytest.raises(TypeError):
        tiltopt.simulate(42)
