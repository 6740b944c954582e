"""Bad files and bad arrays: each ends in one ValueError (a missing file: FileNotFoundError) that
names the file or the argument.
Array-likes of any layout give the same numbers as the contiguous float array (the oracle)."""

import numpy as np
import pytest

import dqmr


@pytest.mark.parametrize(
    "files, error, message",
    [
        ({"a.toml": 'base = "a.toml"\n'}, dqmr.ScenarioError, r"a.toml: base files form a cycle: a.toml -> a.toml"),
        (
            {"a.toml": 'base = "b.toml"\n', "b.toml": 'base = "a.toml"\n'},
            dqmr.ScenarioError,
            r"base files form a cycle: a.toml -> b.toml -> a.toml",
        ),
        ({"a.toml": "base = 1.5\n"}, dqmr.ScenarioError, r"a.toml: base = 1.5: expected a bundled scenario"),
        (
            {"a.toml": 'base = "nowhere.toml"\n'},
            FileNotFoundError,
            r"base = 'nowhere.toml': no such file, nor a bundled scenario \(paper, .*\): '.*nowhere.toml'",
        ),
        ({"a.toml": b'base = "paper"\nname = "\xff\xfe"\n'}, dqmr.ScenarioError, r"a.toml: not UTF-8 text"),
        (
            {"a.toml": 'base = "paper"\nstart_offset = ' + "[" * 1000 + "]" * 1000 + "\n"},
            dqmr.ScenarioError,
            r"a.toml: arrays or tables nested too deep",
        ),
        ({"a.toml": 'base = "paper"\nduration = \n'}, dqmr.ScenarioError, r"a.toml: Invalid value"),
    ],
)
def test_bad_scenario_files_name_the_file(tmp_path, files, error, message):
    for name, text in files.items():
        (tmp_path / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(error, match=message):
        dqmr.Scenario.from_toml(tmp_path / "a.toml")


def test_a_long_chain_of_bases_is_refused(tmp_path):
    for i in range(20):
        (tmp_path / f"s{i}.toml").write_text(f'base = "s{i + 1}.toml"\n' if i < 19 else 'base = "paper"\n')
    with pytest.raises(ValueError, match="more than 16 base files"):
        dqmr.Scenario.from_toml(tmp_path / "s0.toml")


def test_columns_lists_and_integers_give_the_numbers_of_contiguous_floats():
    log = dqmr.Scenario.paper().fly("regulation")
    t_col = np.column_stack([log["t"], log["lambda"]])  # columns of a 2-D array: strided views
    assert not t_col[:, 0].flags.c_contiguous
    assert dqmr.settling_time(t_col[:, 0], t_col[:, 1], 0.05, 16.0) == dqmr.settling_time(
        log["t"].copy(), log["lambda"].copy(), 0.05, 16.0
    )
    assert dqmr.window_stats(t_col[:, 0], t_col[:, 1], 10, 20) == dqmr.window_stats(log["t"].copy(), log["lambda"].copy(), 10, 20)
    v = dqmr.Vehicle.preset("neo11-tilted")
    x = np.column_stack([log["x"][5000], log["x"][6000]])[:, 0]
    assert not x.flags.c_contiguous
    for a, b in zip(dqmr.linearize(v, x), dqmr.linearize(v, log["x"][5000].copy())):
        assert np.array_equal(a, b)
    path = dqmr.Scenario.paper().path
    assert np.array_equal(path.position([0, 1, 2]), path.position(np.array([0.0, 1.0, 2.0])))
    p = log["position"][::7]
    e = dqmr.path_errors(path, log["t"][::7], p, log["s_desired"][::7])
    f = dqmr.path_errors(path, log["t"][::7].copy(), p.copy(), log["s_desired"][::7].copy())
    assert all(np.array_equal(e[k], f[k]) for k in e)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda v, p: dqmr.linearize(v, ["a"] * 14), "x"),
        (lambda v, p: dqmr.linearize(v, [[1.0] * 14]), "x"),
        (lambda v, p: dqmr.linearizing_input(v, np.r_[1.0, np.zeros(13)], mu="fast"), "mu"),
        (lambda v, p: dqmr.state_from_pose(["x", 0, 0], [1, 0, 0, 0]), "position"),
        (lambda v, p: dqmr.Scenario.paper().controller("tracking").command(0.0, ["a"] * 14), "x"),
        (lambda v, p: dqmr.settling_time(["a", "b"], [1, 2], 0.1), "t"),
        (lambda v, p: dqmr.window_stats([0, 1], ["b", "c"], 0, 1), "x"),
        (lambda v, p: dqmr.path_errors(p, [0.0], [["a", 0, 0]], [0.0]), "positions"),
        (lambda v, p: p.position("one"), "s"),
        (lambda v, p: p.closest([[0, 0]]), "points"),
    ],
)
def test_a_value_that_is_not_numbers_names_the_argument(call, name):
    v, p = dqmr.Vehicle.preset("neo11-tilted"), dqmr.Spiral()
    with pytest.raises(ValueError) as err:
        call(v, p)
    said = str(err.value) + " ".join(getattr(err.value, "__notes__", []))
    assert name in said and "Traceback" not in said, said


@pytest.mark.parametrize(
    "files, where, message",
    [
        ({"a.toml": 'base = "paper"\nname = "mine"\n\n[gains]\nkp = "4"\n'}, "a.toml:5:1", r'string "4", expected a gain'),
        (
            {
                "a.toml": 'base = "paper"\n[[disturbances]]\nkind = "hold"\nstart = 9.0\nduration = 7.0\n\n'
                '[[disturbances]]\nkind = "gust"\nstart = 1.0\n'
            },
            "a.toml:7:1",
            r"disturbances\[1\]: missing field `duration`",
        ),
        (
            {"a.toml": 'base = "b.toml"\n', "b.toml": 'base = "paper"\n[gains]\nkd = -1.0\n'},
            "b.toml:3:1",
            r"gains.kd\[0\] = -1: .* \(inherited by .*a.toml\)",
        ),
        ({"a.toml": 'base = "paper"\nvehicle.mass = -3\n'}, "a.toml:2:9", r"vehicle.mass = -3"),  # at `mass`
    ],
)
def test_an_error_in_a_file_points_at_the_line_that_set_the_field(tmp_path, files, where, message):
    # Oracle: the line and column counted by hand in the texts above.
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    with pytest.raises(ValueError) as err:
        dqmr.Scenario.from_toml(tmp_path / "a.toml")
    said = str(err.value)
    assert said.startswith(str(tmp_path / where) + ": "), said
    assert __import__("re").search(message, said) and "\n" not in said, said


def test_a_scenario_that_is_neither_a_file_nor_bundled_says_so(capsys):
    with pytest.raises(
        FileNotFoundError, match=r"scenario: no such file, nor a bundled scenario \(one of paper, .*\): 'nosuch'$"
    ):
        dqmr.Scenario.load("nosuch")
    from dqmr import cli

    assert cli.main(["run", "nosuch", "--out", "never"]) == 2
    assert "no such file, nor a bundled scenario" in capsys.readouterr().err


@pytest.mark.parametrize("controllers", ["tracking", b"pid", 5])
def test_controllers_that_are_not_a_list_are_refused_naming_them(controllers):
    s = dqmr.Scenario.paper()
    for call in (s.run, s.check):
        with pytest.raises(dqmr.ScenarioError, match=r"controllers = .*: expected a list of controller names"):
            call(controllers)


@pytest.mark.parametrize("file", [5, None, ["paper.toml"]])
def test_a_scenario_file_that_is_not_a_path_is_refused_naming_it(file):
    with pytest.raises(dqmr.ScenarioError, match=r"file = .*: expected the path of a scenario file"):
        dqmr.Scenario.from_toml(file)


@pytest.mark.parametrize(
    ("scenarios", "says"),
    [
        ("paper", r"scenarios = 'paper': expected a list of dqmr.Scenario"),
        (5, r"scenarios = 5: expected a list of dqmr.Scenario"),
        ((s for s in ()), r"scenarios = <generator .*: expected a list of dqmr.Scenario"),
        ("one", r"scenarios = <dqmr.scenario.Scenario .*: expected a list of dqmr.Scenario \(one scenario: \[scenario\]\)"),
        (["paper"], r"scenarios\[0\] = 'paper': expected a dqmr.Scenario"),
    ],
)
def test_fly_many_refuses_what_is_not_a_list_of_scenarios_naming_it(scenarios, says):
    if scenarios == "one":
        scenarios = dqmr.Scenario.paper()
    with pytest.raises(dqmr.ScenarioError, match=says):
        dqmr.fly_many(scenarios, "tracking")


def test_fly_many_refuses_controllers_that_are_no_name_nor_list():
    with pytest.raises(dqmr.ScenarioError, match=r"controllers = 5: expected a controller name, or a list"):
        dqmr.fly_many([dqmr.Scenario.paper()], 5)


def test_flight_metrics_takes_a_scenario_by_name_and_refuses_what_is_none():
    s = dqmr.Scenario.paper()
    f = s.fly("tracking")
    by_name = dqmr.flight_metrics("paper", f["t"], f["position"], f["velocity"])
    assert by_name["metrics"] == pytest.approx(
        dqmr.flight_metrics(s, f["t"], f["position"], f["velocity"])["metrics"], nan_ok=True
    )
    with pytest.raises(FileNotFoundError, match="nosuch"):
        dqmr.flight_metrics("nosuch", f["t"], f["position"])


@pytest.mark.parametrize(
    ("call", "says"),
    [
        (lambda t: dqmr.metrics.settling_time(t, t, float("nan")), r"threshold = nan: expected a finite number >= 0"),
        (lambda t: dqmr.metrics.settling_time(t, t, -1.0), r"threshold = -1.0: expected a finite number >= 0"),
        (lambda t: dqmr.metrics.settling_time(t, t, 0.1, float("inf")), r"after = inf: expected a finite number"),
        (lambda t: dqmr.metrics.window_stats(t, t, float("nan"), 1.0), r"start = nan: expected a finite number"),
        (lambda t: dqmr.metrics.window_stats(t, t, 0.0, "b"), r"end = 'b': expected numbers"),
    ],
)
def test_statistics_refuse_thresholds_and_windows_that_are_no_finite_numbers(call, says):
    with pytest.raises(dqmr.ScenarioError, match=says):
        call(np.linspace(0.0, 1.0, 11))
