"""dqmr.fly_many: a batch on threads gives each flight as Scenario.fly does, and refuses bad input."""

import numpy as np
import pytest

import dqmr


def short(seed: int, hold: float = 2.0) -> dqmr.Scenario:
    spec = dqmr.Scenario.paper().spec | {"duration": 12.0, "seed": seed, "sensor_noise": {"position": 0.003}}
    spec["disturbances"] = [{"kind": "hold", "start": 6.0, "duration": hold}]
    return dqmr.Scenario(spec)


def test_a_batch_equals_each_flight_alone():
    scenarios = [short(0), short(1, 3.0), short(2)]
    controllers = ["tracking", "recovery", "recovery-optimal"]
    alone = [s.fly(c) for s, c in zip(scenarios, controllers)]
    # The seeds and holds differ, and so do the flights.
    assert alone[0]["metrics"]["lambda_rms_m"] != alone[2]["metrics"]["lambda_rms_m"]
    for threads in (1, 2):
        many = dqmr.fly_many(scenarios, controllers, threads=threads)
        assert [f["metrics"] for f in many] == [a["metrics"] for a in alone]
        assert [f["controller"] for f in many] == controllers
        assert all(f["error"] is None and f["seconds"] > 0 for f in many)
        assert "t" not in many[0]
    full = dqmr.fly_many(scenarios, controllers, keep="full")
    for f, a in zip(full, alone):
        for key in ("t", "x", "mu", "lambda", "delta", "rotor_commands"):
            np.testing.assert_array_equal(f[key], a[key])
    every = dqmr.fly_many(scenarios[:1], "tracking", keep=25)[0]
    for key in ("t", "position", "lambda", "s_desired"):
        np.testing.assert_array_equal(every[key], alone[0][key][::25])
    assert every["metrics"] == alone[0]["metrics"]


def test_flights_sharing_their_start_carry_its_estimators_state():
    # The same seed and holds of 2 s and 3 s: one flight until the shorter hold ends, which a
    # batch keeping metrics only flies once and copies (flight::batch's families). The copy
    # carries the [estimator]'s state along; restarted, it would take the estimate from the
    # measurement again and the flight would differ.
    scenarios = [dqmr.Scenario(short(0, hold).spec | {"estimator": {"jerk": 2.0}}) for hold in (2.0, 3.0)]
    alone = [s.fly("recovery-optimal")["metrics"] for s in scenarios]
    assert [f["metrics"] for f in dqmr.fly_many(scenarios, "recovery-optimal")] == alone
    raw = short(0, 3.0).fly("recovery-optimal")["metrics"]
    assert raw["lambda_rms_m"] != alone[1]["lambda_rms_m"]


def _fly_in_child(scenario_spec, queue):
    queue.put(dqmr.fly_many([dqmr.Scenario(scenario_spec)], "regulation", threads=2)[0]["metrics"])


def test_batches_at_once_share_a_pool_and_a_forked_child_makes_its_own():
    # Two batches at once from two threads (as a sweep flies them) on one pool of two threads:
    # each the same as alone. Then a process forked from this one (a sweep's process pool) has
    # the pool without its threads: its batch must fly on a pool of its own, not wait forever.
    import multiprocessing
    from concurrent.futures import ThreadPoolExecutor

    scenarios = [short(0), short(1, 3.0)]
    alone = [s.fly("regulation")["metrics"] for s in scenarios]
    with ThreadPoolExecutor(max_workers=2) as ex:
        at_once = list(ex.map(lambda s: dqmr.fly_many([s], "regulation", threads=2)[0]["metrics"], scenarios))
    assert at_once == alone
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_fly_in_child, args=(scenarios[1].spec, queue))
    child.start()
    child.join(timeout=60)
    if child.is_alive():
        child.kill()
    assert child.exitcode == 0, "the forked child did not fly its batch"
    assert queue.get(timeout=5) == alone[1]


def test_a_diverging_flight_keeps_its_reason_and_the_others_fly():
    # Thrown hundreds of kilometres by a pulse: out of the limits at the next control step.
    calm = short(0)
    kick = calm.spec["disturbances"] + [{"kind": "pulse", "start": 3.0, "duration": 0.3, "force": [1e15, 0, 0]}]
    wild = dqmr.Scenario(calm.spec | {"disturbances": kick})
    tracking, diverged = dqmr.fly_many([calm, wild], "tracking", keep="full")
    assert tracking["error"] is None
    alone = wild.fly("tracking")
    assert diverged["error"] == alone["error"] and "crashed" in diverged["error"]
    assert diverged["status"] == alone["status"] == "crashed" and tracking["status"] == "ok"
    lean = dqmr.fly_many([calm, wild], "tracking")
    assert [f["status"] for f in lean] == ["ok", "crashed"]
    assert diverged["metrics"] == alone["metrics"]
    np.testing.assert_array_equal(diverged["t"], alone["t"])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"keep": "some"}, "keep = 'some': expected 'metrics', 'full' or a row step n >= 1"),
        ({"keep": 0}, "keep = 0: expected"),
        ({"keep": 2.5}, "keep = 2.5: expected"),
        ({"keep": True}, "keep = True: expected"),
        ({"controllers": ["tracking", "mpc"]}, "controllers[1]"),
        ({"controllers": ["tracking"]}, "controllers: 1 names for 2 scenarios"),
        ({"threads": 0}, "threads = 0: expected a number of threads >= 1"),
    ],
)
def test_bad_batches_name_the_argument(kwargs, message):
    args = {"scenarios": [short(0), short(1)], "controllers": "tracking"} | kwargs
    with pytest.raises(ValueError) as err:
        dqmr.fly_many(**args)
    assert message in str(err.value)
