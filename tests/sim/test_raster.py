"""sim.raster against scipy.ndimage, which it replaces in the world compiler: the same distance
grid bit for bit and the same regions, numbered alike, on every world preset and on random
bitmaps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import distance_transform_edt, label

from sim.khepera import compile_world, rasterise
from sim.raster import label4, obstacle_distance
from sim.spec import WORLD_PRESETS, world_preset


def assert_same_as_scipy(bitmap: np.ndarray) -> None:
    mine = obstacle_distance(bitmap)
    ref = distance_transform_edt(bitmap == 0)
    assert mine.dtype == ref.dtype and np.array_equal(mine.view(np.uint64), ref.view(np.uint64))
    for radius in (0.5, 3.0, 7.9):
        labels, n = label4(mine > radius)
        ref_labels, ref_n = label(mine > radius)
        assert n == ref_n and np.array_equal(labels, ref_labels)


@pytest.mark.parametrize("name", sorted(WORLD_PRESETS))
def test_every_world_presets_grids_are_scipys(name: str) -> None:
    w = world_preset(name)
    bitmap, _ = rasterise(w)
    assert_same_as_scipy(bitmap)
    clear = distance_transform_edt(bitmap == 0) * w.sensors.pixel_mm
    labels, n = label(clear > w.robot.diameter_mm / 2)  # the pockets as scipy would find them
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    want = (labels != 0) & (labels != int(np.argmax(sizes))) if n > 1 else labels < 0
    assert np.array_equal(compile_world(w).pockets, want.astype(np.uint8))


@settings(max_examples=60, deadline=None)
@given(
    shape=st.tuples(st.integers(1, 40), st.integers(1, 40)),
    density=st.floats(0.01, 0.6),
    seed=st.integers(0, 2**32 - 1),
)
def test_random_bitmaps_match_scipy(shape: tuple[int, int], density: float, seed: int) -> None:
    bitmap = (np.random.default_rng(seed).random(shape) < density).astype(np.uint8)
    bitmap[0, 0] = 1  # at least one obstacle
    assert_same_as_scipy(bitmap)


def test_a_bitmap_without_obstacles_is_refused() -> None:
    with pytest.raises(ValueError, match="no obstacle"):
        obstacle_distance(np.zeros((3, 3), dtype=np.uint8))
