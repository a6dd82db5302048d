"""simulate, Scenario and ControllerParams against `railmill --json simulate`: the same
scenario and seed give the same metrics, bit for bit."""

import math
import pathlib

import numpy as np
import pytest

import railmill
from exact import assert_same, leaves, mismatches


def check_equal(py: railmill.SimResult, js: dict):
    """`railmill.simulate`'s result equals `railmill --json simulate`'s, bit for bit: every
    figure the CLI prints, nested ones (`identification`) included."""
    assert_same(
        {"completed": py.completed, "sim_time_s": py.sim_time_s, "reached_mm": py.reached_mm,
         "scenario": py.scenario, "controller": py.controller, "safety_stop": py.safety_stop,
         "segments": py.segments},
        {k: js[k] for k in ("completed", "sim_time_s", "reached_mm", "scenario", "controller",
                            "safety_stop", "segments")},
        only_json_keys=True,
    )
    assert set(js["segments"]) == set(py.segments)
    assert leaves(js["segments"]) >= 30


def test_the_exact_comparison_finds_every_kind_of_difference():
    js = {"a": 1.0, "b": None, "c": {"d": 2, "e": [0.0, True]}, "f": "x"}
    same = {"a": 1.0, "b": float("nan"), "c": {"d": 2, "e": [0.0, True]}, "f": "x", "extra": 3}
    assert mismatches(same, js, only_json_keys=True) == []
    assert len(mismatches(same, js)) == 1  # `extra`, when the keys must match
    for path, bad in [
        (".a", {**same, "a": math.nextafter(1.0, 2.0)}),
        (".b", {**same, "b": 0.0}),
        (".c.d", {**same, "c": {"d": 2.0, "e": [0.0, True]}}),
        (".c.e[0]", {**same, "c": {"d": 2, "e": [-0.0, True]}}),
        (".c.e[1]", {**same, "c": {"d": 2, "e": [0.0, 1]}}),
        (".c.e", {**same, "c": {"d": 2, "e": [0.0]}}),
        (".c.d", {**same, "c": {"e": [0.0, True]}}),
        (".c", {**same, "c": None}),
        (".f", {**same, "f": "y"}),
    ]:
        assert [m[0] for m in mismatches(bad, js, only_json_keys=True)] == [path], path


@pytest.mark.parametrize("controller,seed", [("fdafc", 7), ("pi-admittance", None)])
def test_simulate_equals_the_cli_bit_for_bit(cli, tmp_path, controller, seed):
    sc = railmill.Scenario.load("paper-sim")
    if seed is not None:
        sc["seed"] = seed
    f = tmp_path / "sc.toml"
    f.write_text(sc.to_toml())
    js = cli("simulate", "--scenario", str(f), "--controller", controller)
    py = railmill.simulate("paper-sim", controller, seed=seed)
    check_equal(py, js)
    # the seed changes the run: the sensor noise and the burr field
    if seed is not None:
        other = railmill.simulate("paper-sim", controller, trace=False)
        assert other.segments["A"]["sd_n"] != py.segments["A"]["sd_n"]


def test_a_key_changed_from_python_runs_as_the_same_key_in_a_file(cli, tmp_path):
    sc = railmill.Scenario.load("paper-sim")
    sc["process.cut.feed_mm_s"] = 6
    sc["process.burr.height_mean_mm"] = 0.04
    assert sc["process.cut.feed_mm_s"] == 6.0
    f = tmp_path / "sc.toml"
    f.write_text(sc.to_toml())
    check_equal(railmill.simulate(sc, "fdafc-normal", trace=False), cli("simulate", "--scenario", str(f), "--controller", "fdafc-normal"))


def test_traces_are_numpy_arrays_named_with_their_units():
    r = railmill.simulate("paper-sim", "fdafc")
    cols = ["t_s", "s_mm", "f_t_n", "f_n_n", "f_res_n", "f_t_true_n", "f_n_true_n",
            "f_t_ref_n", "f_n_ref_n", "feed_mm_s", "x_c_um", "deflection_um", "depth_um"]
    assert list(r.trace) == cols
    n = len(r.trace["t_s"])
    assert n > 1000
    for c in cols:
        a = r.trace[c]
        assert isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (n,)
        assert np.all(np.isfinite(a)), c
        # handed over without a copy: the array's memory is owned by the Rust vector
        assert not a.flags.owndata
    assert np.all(np.diff(r.trace["t_s"]) > 0)
    assert r.trace["f_n_n"].max() > 10.0  # it cut
    assert r.run_wall_s > 0 and r.control_cycles > 0
    assert railmill.simulate("paper-sim", "none", trace=False).trace["t_s"].size == 0


def test_params_given_from_python_change_the_run_and_are_validated():
    # the parameters paper-sim gives fdafc (its control.params = "tuned": tuned-fdafc)
    p = railmill.ControllerParams.of_scenario("paper-sim", "fdafc")
    assert p == railmill.ControllerParams.load("tuned-fdafc")
    base = railmill.simulate("paper-sim", "fdafc", params=p, trace=False)
    assert_same(base.segments, railmill.simulate("paper-sim", "fdafc", trace=False).segments)
    p["tangential.feed_bound"] = 0.1
    assert p["tangential.feed_bound"] == 0.1
    changed = railmill.simulate("paper-sim", "fdafc", params=p, trace=False)
    assert mismatches(changed.segments, base.segments) != []
    with pytest.raises(railmill.RangeError) as e:
        p["tangential.feed_bound"] = 1.5
    assert e.value.key == "tangential.feed_bound" and e.value.value == "1.5"
    assert e.value.allowed == "0 < x < 1"
    assert p["tangential.feed_bound"] == 0.1  # unchanged by the refused value
    with pytest.raises(railmill.ConfigError) as e:
        p["tangential.update"] = "sideways"
    assert e.value.key == "tangential.update"


def test_bad_scenario_keys_and_values_raise_named_errors():
    sc = railmill.Scenario.load("paper-sim")
    with pytest.raises(railmill.RangeError) as e:
        sc["sensor.rate_hz"] = 5000.0
    assert (e.value.key, e.value.value) == ("sensor.rate_hz", "5000")
    assert e.value.allowed.startswith("1..=1000") and f"outside {e.value.allowed}" in str(e.value)
    with pytest.raises(railmill.RangeError) as e:
        sc["process.cut.feed_mm_s"] = float("nan")
    assert e.value.key == "process.cut.feed_mm_s"
    with pytest.raises(railmill.UnknownKeyError) as e:
        sc["process.cut.speed"] = 1.0
    assert e.value.key == "process.cut.speed" and "process.cut.feed_mm_s" in str(e.value)
    with pytest.raises(KeyError):
        sc["nope"]
    with pytest.raises(railmill.ConfigError) as e:
        sc["process.cutter.flutes"] = 2.5
    assert e.value.key == "process.cutter.flutes" and "integer" in str(e.value)
    with pytest.raises(railmill.ConfigError):
        railmill.simulate(sc, "pid")
    with pytest.raises(railmill.ConfigError) as e:
        railmill.Scenario.load("no-such-scenario")
    assert "paper-sim" in str(e.value)
    assert sc == railmill.Scenario.load("paper-sim")  # every refused change left it alone


def test_a_scenario_round_trips_and_pickles():
    import pickle

    sc = railmill.Scenario.load("paper-experiment")
    sc["seed"] = 11
    again = railmill.Scenario.from_toml(sc.to_toml(), sc.origin)
    assert again == sc and again.seed == 11
    assert pickle.loads(pickle.dumps(sc)) == sc
    p = railmill.ControllerParams.load("paper")
    assert pickle.loads(pickle.dumps(p)) == p
    assert "process.cut.feed_mm_s" in sc and "nope" not in sc
    assert len(sc.keys()) > 50
