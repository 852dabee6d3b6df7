"""`python -m kinteach_gui.bench` prints one well-formed JSON line per measurement (docs/architecture.md, Benchmarks)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from kinteach_gui.backends.operator import APPROACH_S, SETTLE_S
from kinteach_gui.bench.__main__ import GROUPS, main
from tests.backends.ur_rig import ur_ports


def run_group(*args: str) -> list[dict]:
    """The JSON lines of `python -m kinteach_gui.bench GROUP --repeat 1 ...`."""
    result = subprocess.run([sys.executable, "-m", "kinteach_gui.bench", *args[:1], "--repeat", "1", *args[1:]],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return [json.loads(line) for line in result.stdout.splitlines()]


def test_every_line_has_a_value_and_a_baseline_from_the_same_run() -> None:
    rows = run_group("startup")
    assert [row["name"] for row in rows] == ["cli_version_ms", "gui_first_screen_ms"]
    for row in rows:
        assert set(row) == {"name", "value", "unit", "baseline", "baseline_value", "ratio", "params"}
        assert row["unit"] == "ms" and row["value"] > 0 and row["baseline_value"] > 0
        assert row["ratio"] == pytest.approx(row["baseline_value"] / row["value"], rel=1e-3)


def test_the_validate_group_measures_against_the_naive_checker() -> None:
    rows = run_group("validate", "--quick")
    assert [row["name"] for row in rows] == ["validate_101_points_s", "validate_1001_points_s"]
    assert all(row["baseline"] == "naive_fcl_per_sample" and row["params"]["pairs"] > 30 for row in rows)


def test_the_storage_group_reports_the_real_time_margin() -> None:
    rows = run_group("storage", "--quick")
    assert [row["name"] for row in rows] == ["write_6s_500hz_s", "read_10000_messages_s"]
    assert rows[0]["params"]["messages"] == 9000
    assert rows[0]["params"]["realtime_margin"] == pytest.approx(6 / rows[0]["value"], rel=0.01)


def test_the_motion_group_compares_with_per_sample_python() -> None:
    rows = run_group("motion", "--quick")
    assert [row["name"] for row in rows] == ["learn_ms", "plan_1001_points_ms", "cartesian_nonoscillating_plan_1001_points_ms",
                                             "cartesian_ude_plan_1001_points_ms"]
    assert rows[0]["params"]["relative_weight_difference"] < 1e-10  # the baseline computes the same weights
    assert [row["baseline"] for row in rows[2:]] == ["per_sample_python", "numpy_rk4_same_nodes"]
    assert rows[3]["params"]["baseline_difference_rad"] < 1e-6  # the baseline integrates the same system
    assert rows[2]["params"]["baseline_difference_m"] < 2e-3  # the same motion, to within Euler's step


def test_the_multidemo_group_compares_with_dtaidistance_and_scikit_learn() -> None:
    rows = run_group("multidemo", "--quick")
    assert [row["name"] for row in rows] == ["dtw_1000x3_ms", "gmm_gmr_5x1000x6_ms"]
    assert [row["baseline"] for row in rows] == ["dtaidistance_c_cost_only", "sklearn_gaussian_mixture_fit"]
    assert rows[0]["params"]["window"] == 100 and rows[1]["params"]["samples"] == 5000
    assert all(row["value"] > 0 and row["baseline_value"] > 0 for row in rows)


def test_the_sim_group_measures_the_engine_loop() -> None:
    (row,) = run_group("sim", "--quick")
    assert row["name"] == "sim_realtime_factor" and row["baseline"] == "bare_mj_step"
    assert row["params"]["simulated_s"] == pytest.approx(APPROACH_S + 2.0 + SETTLE_S, abs=0.01) and row["value"] > 1.0


def test_an_unknown_group_lists_the_valid_ones(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["gpu"])
    assert exit_.value.code == 2
    assert f"unknown group 'gpu'; valid groups: {', '.join(GROUPS)}" in capsys.readouterr().err


@pytest.mark.slow
def test_the_ui_latency_group_compares_live_plots_with_none() -> None:
    rows = run_group("ui_latency", "--quick")
    assert [row["name"] for row in rows] == ["ui_latency_p50_ms", "ui_latency_p99_ms"]
    assert [row["baseline"] for row in rows] == ["plots_off_p50_ms", "plots_off_p99_ms"]
    assert all(row["unit"] == "ms" and row["value"] >= 0 and row["params"]["rate_hz"] == 500 for row in rows)
    assert rows[0]["params"]["ticks"] > 10  # the event loop kept ticking while the robot was recorded (fewer under load)


@pytest.mark.slow
def test_the_ur_group_measures_connecting_and_streaming_against_bare_ur_rtde() -> None:
    with ur_ports():
        rows = run_group("ur", "--quick")
    assert [(row["name"], row["baseline"]) for row in rows] == [
        ("ur_connect_s", "bare_ur_rtde_connect"), ("ur_missed_cycles_pct", "bare_ur_rtde_poll_loop")]
    connect, missed = rows
    assert 0 < connect["baseline_value"] < connect["value"] < 10  # a driver process costs more than no process
    assert 0.01 <= missed["value"] <= 100 and missed["unit"] == "%"  # a share; how much is the bench's to say


def test_the_refine_group_measures_one_rls_update_against_a_batch_refit() -> None:
    rows = run_group("refine", "--quick")
    assert [row["name"] for row in rows] == ["rls_update_6d_us", "rls_update_7d_us"]
    for row in rows:
        assert row["baseline"] == "batch_refit_500_samples" and row["value"] > 0 and row["baseline_value"] > 0
        assert row["params"]["bases"] == 50 and row["params"]["budget_us"] == 50
