"""The `gadanho2003` world is frozen: the reproduction's numbers are only comparable if it never
changes (issue 9, docs/calibration.md)."""

from __future__ import annotations

import hashlib
import json

import pytest

from sim.spec import GADANHO2003_FILE, WORLD_PRESETS, default_world, world_preset

FROZEN_SHA256 = "f7c249e8f5bdf66a8f9d6b6d55cd3e8cc51268605cf3ff9a3e85d93d0831012d"


def test_gadanho2003_file_is_unchanged() -> None:
    digest = hashlib.sha256(GADANHO2003_FILE.read_bytes()).hexdigest()
    assert digest == FROZEN_SHA256, "sim/gadanho2003.json is frozen; make a new world instead"


def test_gadanho2003_means_what_the_file_says() -> None:
    """Every field is stored: a field added to WorldSpec later, with a default, would make the
    dump differ from the file and fail here instead of silently changing the frozen world."""
    world = world_preset("gadanho2003")
    assert world.model_dump(mode="json") == json.loads(GADANHO2003_FILE.read_text())
    assert world.name == "gadanho2003"


def test_gadanho2003_holds_the_calibrated_energy_values() -> None:
    energy = world_preset("gadanho2003").energy
    assert (energy.gain, energy.rear_threshold) == (0.05, 0.2)  # docs/calibration.md step 3


def test_world_presets_are_listed_and_unknown_names_explained() -> None:
    assert {"default", "michel", "gadanho2003"} <= set(WORLD_PRESETS)
    assert world_preset("default") == default_world()
    with pytest.raises(KeyError, match="unknown world 'nope'; known: default, gadanho2003"):
        world_preset("nope")
