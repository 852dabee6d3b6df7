"""Refinement numerics: RLS against its closed form, the bounded covariance, reversals, the speed profile."""

from __future__ import annotations

import numpy as np
import pytest

from kinteach_gui.core.errors import InputError
from kinteach_gui.motion.refinement import (
    PathGeometry,
    RecursiveRefiner,
    SpeedProfile,
    across,
    distances_to_path,
    progress_features,
    ridge_correction,
)


def test_rls_without_forgetting_equals_the_closed_form_ridge_solution() -> None:
    rng = np.random.default_rng(3)
    u = rng.uniform(0.0, 1.0, 400)
    targets = np.column_stack([np.sin(3 * u), u**2, np.cos(5 * u)]) * 0.02
    refiner = RecursiveRefiner(3, 30, forgetting=1.0, reset_covariance=1e3)
    for ui, target in zip(u, targets, strict=True):
        refiner.update(ui, target - refiner.correction(ui))  # the residual, as a person's push measures it
    expected = ridge_correction(u, targets, 30, regularization=1e-3)
    np.testing.assert_allclose(refiner.weights_, expected, atol=1e-9, rtol=0)


def test_forgetting_keeps_the_covariance_of_unvisited_bases_bounded() -> None:
    refiner = RecursiveRefiner(3, 50, forgetting=0.995, reset_covariance=1.0)
    for _ in range(5000):  # 50 s at 100 Hz in one place: λ⁻ⁿ would be 1e11 there
        refiner.update(0.1, np.array([0.001, 0.0, 0.0]))
    diagonal = np.diagonal(refiner.covariance_)
    assert diagonal.max() <= 1.0 + 1e-12 and np.all(np.linalg.eigvalsh(refiner.covariance_) > -1e-12)
    assert np.all(np.isfinite(refiner.weights_)) and refiner.correction(0.1)[0] > 0.01
    assert abs(refiner.correction(0.9)[0]) < 1e-6  # far from where it learned, the path stays


def test_a_correction_is_learned_the_same_with_random_reversals_as_in_one_direction() -> None:
    """A person pushes back and forth (a reversal every 0.2–1 s) over a path whose wanted offset is known:
    the result matches the one-directional passes within 0.5 mm."""
    wanted = lambda u: 0.02 * np.sin(np.pi * np.clip(3 * u - 1, 0, 1)) ** 2 * np.array([0.0, 0.0, 1.0])  # noqa: E731
    dt, duration = 0.01, 6.0  # 100 Hz updates over a 6 s path

    def learn(directions) -> RecursiveRefiner:
        refiner = RecursiveRefiner(3, 50)
        u, last = 0.0, 1
        for direction in directions:
            if direction != last:
                refiner.reset_covariance()
                last = direction
            # The compliant arm settles halfway to where the hand holds it (hand 500 N/m against 500 N/m).
            refiner.update(u, 0.5 * (wanted(u) - refiner.correction(u)))
            u = min(1.0, max(0.0, u + direction * dt / duration))
        return refiner

    one_way = ([1] * 600 + [-1] * 600) * 3  # three passes there and back
    rng = np.random.default_rng(7)
    reversing = []
    for heading in [1, -1] * 3:  # the same passes, each with a turn back every 0.2–1 s
        progress = 0
        while progress < 600:
            ahead = int(rng.uniform(20, 100))  # 0.2–1 s at 100 Hz
            back = int(rng.uniform(20, 100) * 0.5)
            reversing += [heading] * ahead + [-heading] * back
            progress += ahead - back
    grid = np.linspace(0.0, 1.0, 501)
    a, b = learn(one_way).correction(grid), learn(reversing).correction(grid)
    truth = np.array([wanted(u) for u in grid])
    assert np.abs(a - truth).max() < 1e-3  # the one-directional passes learned the offset
    assert np.linalg.norm(a - b, axis=1).max() < 0.5e-3


def test_features_are_normalised_and_the_displacement_is_taken_across_the_path() -> None:
    x = progress_features(np.array([0.0, 0.37, 1.0]), 20)
    np.testing.assert_allclose(x.sum(axis=1), 1.0)
    d = across(np.array([0.003, 0.002, 0.0]), np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(d, [0.0, 0.002, 0.0])


def test_the_tangent_is_a_chord_ahead_and_behind_at_the_end() -> None:
    u = np.linspace(0.0, 1.0, 201)
    positions = np.column_stack([0.2 * u, np.zeros_like(u), np.zeros_like(u)])
    geometry = PathGeometry(u, positions, look_ahead=0.005)
    first, last = geometry.chord(0.5)
    assert last > first == 0.5 and geometry.arc_at(last) - geometry.arc_at(first) == pytest.approx(0.005)
    first, last = geometry.chord(1.0)
    assert last == 1.0 and geometry.arc_at(1.0) - geometry.arc_at(first) == pytest.approx(0.005)
    with pytest.raises(InputError, match="no direction to push along"):
        PathGeometry(u, positions * 0.01)


def test_the_speed_profile_is_fitted_and_slows_a_plan_where_it_was_taught() -> None:
    u = np.linspace(0.0, 1.0, 2000)
    nu = np.where((u > 1 / 3) & (u < 2 / 3), 0.5, 1.0)
    nu[::7] = 0.0  # pauses: left out of the fit
    profile = SpeedProfile().fit(u, nu)
    assert profile(np.array([0.5]))[0] == pytest.approx(0.5, abs=0.01)
    assert profile(np.array([0.1, 0.9])) == pytest.approx([1.0, 1.0], abs=0.01)
    assert np.all((profile.weights_ >= 0.5 - 1e-12) & (profile.weights_ <= 1.0 + 1e-12))  # no overshoot
    times = np.linspace(0.0, 3.0, 301)
    positions = times[:, None] / 3.0
    new_times, new_positions = profile.retime(times, positions, 3.0)
    middle = (new_positions[:, 0] > 1 / 3) & (new_positions[:, 0] < 2 / 3)
    assert middle.sum() * 0.01 == pytest.approx(2.0, rel=0.05)  # the middle second takes two
    assert np.all(np.diff(new_positions[:, 0]) >= 0) and new_positions[-1, 0] == pytest.approx(1.0)
    with pytest.raises(InputError, match="fewer than 2 samples"):
        SpeedProfile().fit(np.array([0.5]), np.array([0.01]))


def test_distances_to_a_polyline() -> None:
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    points = np.array([[0.5, 0.1, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.0, 0.2]])
    np.testing.assert_allclose(distances_to_path(points, path), [0.1, 1.0, np.hypot(1.0, 0.2)])
