"""Litres per tree from a pass's spray output: attribution on arrays built by hand."""
import numpy as np
import pytest

from gateway.asapplied.pertree import SprayOutput, TreeExtents, doses_per_tree, tree_of_step


def _output(x, litres):
    x = np.asarray(x, float)
    return SprayOutput(np.arange(x.size) * 0.1, x, np.asarray(litres, float))


def test_tree_of_step_inside_edges_and_gaps():
    starts, ends = np.array([1.0, 3.0]), np.array([2.0, 4.5])
    x = np.array([0.5, 1.0, 1.99, 2.0, 2.5, 3.0, 4.49, 4.5, 9.0])
    assert tree_of_step(x, starts, ends).tolist() == [-1, 0, 0, -1, -1, 1, 1, -1, -1]


def test_each_step_goes_to_the_tree_of_its_side_and_section():
    # nozzles move 0.5 m per step; two sections; left tree [1, 2), right trees [0.5, 1.5) and [2.5, 3.5)
    x = np.arange(0.0, 4.0, 0.5)                        # 0, 0.5, ..., 3.5
    litres = np.zeros((x.size, 2, 2))
    litres[:, 0, 0] = 1.0                               # left section 1: 1 l every step
    litres[:, 1, 1] = 0.1 * np.arange(x.size)           # right section 2: rising
    trees = TreeExtents(side=np.array([1, 0, 1]), start_m=np.array([2.5, 1.0, 0.5]),
                        end_m=np.array([3.5, 2.0, 1.5]), volume_m3=np.array([2.0, 4.0, 0.0]))
    d = doses_per_tree(_output(x, litres), trees)
    # left tree holds x = 1.0 and 1.5; right tree 0 holds 2.5, 3.0; right tree 2 holds 0.5, 1.0
    np.testing.assert_allclose(d.litres_sections, [[0, 0.5 + 0.6], [2.0, 0], [0, 0.1 + 0.2]])
    np.testing.assert_allclose(d.litres, [1.1, 2.0, 0.3])
    np.testing.assert_allclose(d.l_per_m3[:2], [0.55, 0.5])
    assert np.isnan(d.l_per_m3[2])                      # no volume: no l/m3 rather than infinity
    # everything else was off target; nothing is lost or counted twice
    np.testing.assert_allclose(d.off_target_l, [8 - 2.0, litres[:, 1].sum() - 1.4])
    assert d.litres.sum() + d.off_target_l.sum() == pytest.approx(d.total_l)
    assert d.l_per_m3_overall() == pytest.approx((1.1 + 2.0 + 0.3) / 6.0)
    np.testing.assert_allclose(d.t_center_s, [0.6, 0.3, 0.2])


def test_overlapping_trees_on_one_side_are_refused_with_both_named():
    trees = TreeExtents(side=np.array([0, 0]), start_m=np.array([1.0, 1.8]), end_m=np.array([2.0, 3.0]),
                        volume_m3=np.array([1.0, 1.0]))
    with pytest.raises(ValueError, match=r"trees 0 and 1 on the left side overlap"):
        doses_per_tree(_output([0.0], np.zeros((1, 2, 1))), trees)


@pytest.mark.parametrize("bad, match", [
    (dict(litres=np.full((2, 2, 1), -1.0)), r"litres: step 0 holds a negative"),
    (dict(litres=np.zeros((2, 1, 1))), r"litres: shape \(2, 1, 1\), expected \(2, 2, sections\)"),
    (dict(x=[0.0, np.nan]), r"x_m: step 1 is not finite"),
])
def test_bad_spray_output_is_refused_naming_where(bad, match):
    x = bad.get("x", [0.0, 1.0])
    litres = bad.get("litres", np.zeros((2, 2, 1)))
    trees = TreeExtents(np.array([0]), np.array([0.0]), np.array([1.0]), np.array([1.0]))
    with pytest.raises(ValueError, match=match):
        doses_per_tree(_output(x, litres), trees)


def test_a_tree_that_ends_before_it_starts_is_refused():
    trees = TreeExtents(np.array([1]), np.array([2.0]), np.array([2.0]), np.array([1.0]))
    with pytest.raises(ValueError, match=r"tree 0 ends at 2.0 m, not after its start"):
        doses_per_tree(_output([0.0], np.zeros((1, 2, 1))), trees)
