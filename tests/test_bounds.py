"""Lower bounds: never above the optimum (Held-Karp's exact order) or any tour, and close to
them where the literature says they are."""

from __future__ import annotations

import numpy as np
import pytest

import shoal
from shoal.planning.bounds import assignment_bound, held_karp_bound, tour_lower_bound
from shoal.planning.order import exact_order, order_tour

RNG = np.random.default_rng(1216)


def _euclidean(n: int) -> np.ndarray:
    points = RNG.uniform(0, 10, (n, 2))
    return np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))


@pytest.mark.parametrize("closed", [True, False])
def test_the_bounds_never_exceed_the_exact_optimum(closed):
    for _ in range(20):
        n = int(RNG.integers(4, 12))
        symmetric = _euclidean(n)
        exact = exact_order(symmetric, closed).length
        bound, name = tour_lower_bound(symmetric, closed, exact, symmetric=True)
        assert name == "Held-Karp 1-tree" and bound <= exact * (1 + 1e-9)
        assert bound >= 0.9 * exact  # the Held-Karp bound is tight on small plane instances
        skewed = symmetric * RNG.uniform(0.7, 1.3, (n, n))
        exact = exact_order(skewed, closed).length
        bound, name = tour_lower_bound(skewed, closed, exact, symmetric=False)
        assert name == "assignment" and bound <= exact * (1 + 1e-9)


def test_on_larger_instances_the_bounds_are_ordered_below_the_colonys_tour():
    """assignment <= Held-Karp <= any tour, and Held-Karp within 3% of a good tour (it is
    typically about 1% below the optimum on plane instances; on TSPLIB's eil51, berlin52 and
    kroA100 0.83%, 0% and 1.65%: docs/benchmarks.md)."""
    for n in (40, 70, 100):
        lengths = _euclidean(n)
        tour = order_tour(lengths, "mmas", rng=n).length
        bound = held_karp_bound(lengths, tour)
        assert assignment_bound(lengths) <= bound <= tour * (1 + 1e-9)
        assert bound >= 0.97 * tour


def test_a_large_mission_reports_a_bound_below_its_tour():
    points = [[float(x), float(y)] for x, y in RNG.uniform(1, 19, (20, 2))]
    scenario = shoal.scenario_from_dict(
        {
            "world": {"bounds": [0.0, 0.0, 20.0, 20.0]},
            "mission": {"start": points[0], "targets": points[1:]},
        }
    )
    tour = shoal.plan(scenario)
    assert tour.optimum is None and tour.lower_bound is not None
    assert tour.bound_name == "Held-Karp 1-tree"
    assert tour.lower_bound <= tour.length * (1 + 1e-9)
    assert tour.bound_gap_percent is not None and 0.0 <= tour.bound_gap_percent < 3.0
    again = shoal.Plan.from_dict(tour.to_dict())
    assert again.lower_bound == tour.lower_bound and again.bound_name == tour.bound_name
