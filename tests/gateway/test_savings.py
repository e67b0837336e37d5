"""Seed equations 7-10 against values computed by hand from the seed's Table 1 inputs."""
import math

import pytest

from gateway import savings as sv


def test_equation_7_trv_always_on():
    # 0.033 l/m3 * 3.79 m * 1.5 m * 92 m = 0.033 * 523.02 m3 = 17.25966 l
    assert sv.row_volume_m3(3.79, 1.5, 92.0) == pytest.approx(523.02)
    assert sv.spray_on_l(0.033, 3.79, 1.5, 92.0) == pytest.approx(17.25966)


def test_equation_8_on_off_uses_displacement_with_trees():
    # 0.033 * 3.79 * 1.5 * 65.93 = 12.36879765 l
    assert sv.spray_on_off_l(0.033, 3.79, 1.5, 65.93) == pytest.approx(12.36879765)


def test_equation_9_tree_volume():
    assert sv.spray_tree_volume_l(0.033, 123.52) == pytest.approx(4.07616)


def test_equation_10_half_the_litres_over_half_the_inter_row():
    ca = sv.covered_area_m2(92.0, 4.5)
    assert ca == pytest.approx(207.0)                      # seed: "207 m2" per side
    assert sv.litres_per_hectare(17.25966, ca) == pytest.approx(416.9)   # seed: 417 l/ha
    assert sv.litres_per_hectare(12.36879765, ca) == pytest.approx(298.7632, rel=1e-6)  # seed: 299


def test_savings_match_seed_table_1_percentages():
    v_on = sv.spray_on_l(0.033, 3.79, 1.5, 92.0)
    assert sv.saving_percent(sv.spray_on_off_l(0.033, 3.79, 1.5, 65.93), v_on) == pytest.approx(28.34, abs=0.005)
    assert sv.saving_percent(sv.spray_tree_volume_l(0.033, 123.52), v_on) == pytest.approx(76.38, abs=0.005)


def test_displacement_with_trees_counts_overlaps_once():
    assert sv.displacement_with_trees_m([0.0, 2.0, 2.5, 10.0], [1.5, 3.0, 4.0, 10.5]) == pytest.approx(1.5 + 2.0 + 0.5)
    assert sv.displacement_with_trees_m([], []) == 0.0
    with pytest.raises(ValueError, match="ends before it starts"):
        sv.displacement_with_trees_m([2.0], [1.0])


def test_mean_spacing():
    assert sv.mean_spacing_m([5.0, 1.0, 3.0, 9.0]) == pytest.approx(8.0 / 3)
    assert sv.mean_spacing_m([1.0]) is None


@pytest.mark.parametrize("call", [
    lambda: sv.litres_per_hectare(10.0, 0.0),
    lambda: sv.saving_percent(1.0, 0.0),
    lambda: sv.row_volume_m3(-1.0, 1.5, 92.0),
    lambda: sv.spray_on_l(float("nan"), 3.0, 1.5, 92.0),
])
def test_bad_inputs_are_refused_not_divided(call):
    with pytest.raises(ValueError):
        call()


def test_side_savings_follow_the_equations():
    heights = [3.5, 4.0, 3.8]
    volumes = [2.5, 3.0, 2.0]
    start, end = [1.0, 3.0, 5.0], [2.6, 4.5, 6.8]
    s = sv.side_savings(heights, volumes, start, end, [1.8, 3.75, 5.9], displacement_m=10.0,
                        k=0.04, row_width_m=1.2, row_spacing_m=4.0)
    rh = sum(heights) / 3
    v_on = 0.04 * rh * 1.2 * 10.0
    dwt = 1.6 + 1.5 + 1.8
    assert s.tree_count == 3 and s.mean_height_m == pytest.approx(rh)
    assert s.covered_area_m2 == pytest.approx(20.0)
    assert s.on_l == pytest.approx(v_on)
    assert s.on_l_per_ha == pytest.approx(v_on / 2 / 20.0 * 1e4)
    assert s.displacement_with_trees_m == pytest.approx(dwt)
    assert s.on_off_l == pytest.approx(0.04 * rh * 1.2 * dwt)
    assert s.saving_on_off_pct == pytest.approx((1 - dwt / 10.0) * 100)
    assert s.tree_volume_l == pytest.approx(0.04 * 7.5)
    assert s.saving_tree_volume_pct == pytest.approx((1 - 0.3 / v_on) * 100)
    assert s.mean_spacing_m == pytest.approx((5.9 - 1.8) / 2)
    assert s.notes == ()


def test_side_without_trees_gives_none_and_a_note():
    s = sv.side_savings([], [], [], [], [], displacement_m=92.0)
    assert s.tree_count == 0
    assert s.on_l is None and s.saving_on_off_pct is None and s.saving_tree_volume_pct is None
    assert s.tree_volume_l == 0.0 and s.tree_volume_l_per_ha == 0.0
    assert any("no trees" in n for n in s.notes)


def test_no_displacement_gives_no_rates():
    s = sv.side_savings([3.0], [2.0], [0.0], [1.0], [0.5], displacement_m=0.0)
    assert s.on_l_per_ha is None and s.tree_volume_l_per_ha is None
    assert s.saving_on_off_pct is None  # V[ON] is 0 l: a saving against nothing is not a number
    assert any("displacement" in n for n in s.notes)
    assert not math.isnan(s.tree_volume_l)
