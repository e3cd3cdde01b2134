"""The benchmark timing helpers: interleaved rounds and per-round ratios."""

import numpy as np
import pytest

from fieldplan.app.bench import (
    format_table,
    interleaved_times,
    median_ratio,
    run_self_collision_bench,
)
from fieldplan.errors import ParameterError


def test_interleaved_times_calls_each_function_once_per_round_in_turn():
    calls = []
    times = interleaved_times({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, 3)
    assert calls == ["a", "b"] * 3
    assert set(times) == {"a", "b"}
    assert all(t.shape == (3,) for t in times.values())


def test_median_ratio_is_the_median_of_per_round_ratios():
    slow = np.array([10.0, 30.0, 100.0])
    fast = np.array([1.0, 2.0, 4.0])  # per-round ratios 10, 15, 25
    assert median_ratio(slow, fast) == pytest.approx(15.0)


@pytest.mark.parametrize("rounds", [{"rounds": 0}, {"thread_rounds": 0}])
def test_bench_rounds_must_be_positive_raises_parameter_error(rounds):
    with pytest.raises(ParameterError, match="rounds"):
        run_self_collision_bench(n=10, peers=(), **rounds)


@pytest.mark.parametrize("threads", [1, 2])
def test_bench_reports_the_machine_ceiling_beside_the_thread_speed_ups(threads):
    from fieldplan import _core

    before = _core.num_threads()
    _core.set_num_threads(threads)
    try:
        result = run_self_collision_bench(robot="demo", n=20, rounds=1, thread_rounds=3, peers=())
    finally:
        _core.set_num_threads(before)
    text = format_table(result)
    if threads > 1:
        ratio = result["ratios"]["check, all threads vs 1"]
        assert result["thread_rounds"] == 3 and "median of 3 rounds" in text
        assert f"all threads vs 1: {ratio:.2f}x" in text
        assert f"all threads vs 1: {result['machine_scaling']:.2f}x" in text
    else:
        assert result["machine_scaling"] is None and result["thread_rounds"] == 0
        assert "machine ceiling" not in text and "check, all threads vs 1" not in result["ratios"]


def test_bench_runs_a_urdf_of_your_own_with_its_srdf(tmp_path):
    from fieldplan import CollisionChecker
    from fieldplan.data import demo_srdf_path, demo_urdf_path

    own = tmp_path / "my_arm.urdf"
    own.write_text(demo_urdf_path().read_text())  # a copy outside the package, meshes beside it
    (tmp_path / "meshes").symlink_to(demo_urdf_path().parent / "meshes")
    bare = run_self_collision_bench(robot=own, n=20, rounds=1, thread_rounds=1, peers=())
    with_srdf = run_self_collision_bench(robot=str(own), srdf=demo_srdf_path(), n=20, rounds=1,
                                         thread_rounds=1, peers=())
    assert bare["robot"] == with_srdf["robot"] == "fieldplan_demo_arm"
    assert bare["n_pairs"] == len(CollisionChecker(own).pairs("self")) > with_srdf["n_pairs"] == 9


def test_bench_names_the_choices_for_an_unknown_robot_and_a_missing_urdf(tmp_path):
    from fieldplan import MissingFileError

    with pytest.raises(ParameterError, match=r"'pandas'; choose one of \['demo', 'panda', 'ur5'\] or give a URDF file"):
        run_self_collision_bench(robot="pandas", n=10, peers=())
    with pytest.raises(MissingFileError, match="nowhere.urdf"):
        run_self_collision_bench(robot=tmp_path / "nowhere.urdf", n=10, peers=())
