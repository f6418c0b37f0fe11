"""The frozen worlds never change: a reproduction's numbers are only comparable if its world
stays what it was (issue 9, issue 20, docs/calibration.md)."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import pytest

from sim.spec import (
    DEFAULT_WORLD,
    GADANHO2003_ADDED,
    GADANHO2003_FILE,
    GADANHO2003V2_ADDED,
    GADANHO2003V2_FILE,
    GADANHO2003V3_FILE,
    WORLD_PRESETS,
    EnergySpec,
    PhysicsSpec,
    default_world,
    world_preset,
)

FROZEN = {
    GADANHO2003_FILE: "f7c249e8f5bdf66a8f9d6b6d55cd3e8cc51268605cf3ff9a3e85d93d0831012d",
    GADANHO2003V2_FILE: "7080e43397ed588a79669d747db2e97c5bf50120d640991d5966307546a2faa0",
    GADANHO2003V3_FILE: "a00a51b3aa21659b62c60651baf795327595604e01049bd18a377975a9b07622",
}


@pytest.mark.parametrize("path", list(FROZEN), ids=lambda p: p.name)
def test_frozen_world_file_is_unchanged(path: Path) -> None:
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert digest == FROZEN[path], f"{path.name} is frozen; make a new world instead"


def test_gadanho2003v3_means_what_the_file_says() -> None:
    """Every field is stored: a field added to WorldSpec later, with a default, would make the
    dump differ from the file and fail here instead of silently changing the frozen world."""
    world = world_preset("gadanho2003v3")
    assert world.model_dump(mode="json") == json.loads(GADANHO2003V3_FILE.read_text())


def test_gadanho2003v2_means_what_the_file_says() -> None:
    """The second world's file predates the side push; it takes the value that reproduces it
    (`GADANHO2003V2_ADDED`: none), and nothing else may be missing from the file."""
    dump = world_preset("gadanho2003v2").model_dump(mode="json")
    assert dump["physics"].pop("side_push_mm") == 0.0
    assert GADANHO2003V2_ADDED == {"physics": {"side_push_mm": 0.0}}
    assert dump == json.loads(GADANHO2003V2_FILE.read_text())


def test_the_third_world_is_the_second_with_michels_side_push() -> None:
    v2 = world_preset("gadanho2003v2").model_dump(mode="json")
    v3 = world_preset("gadanho2003v3").model_dump(mode="json")
    assert v3.pop("name") == "gadanho2003v3" and v2.pop("name") == "gadanho2003v2"
    pixel = world_preset("gadanho2003v3").sensors.pixel_mm
    assert v3["physics"].pop("side_push_mm") == 2.0 == pixel  # one of Michel's pixels
    assert v2["physics"].pop("side_push_mm") == 0.0
    assert v2 == v3


def test_gadanho2003_means_what_the_file_says() -> None:
    """The first world's file predates some fields; they take the values that reproduce it
    (`GADANHO2003_ADDED`), and nothing else may be missing from the file."""
    dump = world_preset("gadanho2003").model_dump(mode="json")
    stored = json.loads(GADANHO2003_FILE.read_text())
    for block, values in GADANHO2003_ADDED.items():
        for key, value in values.items():
            assert dump[block].pop(key) == value
    assert dump == stored
    assert dump["name"] == "gadanho2003"


def test_fields_added_after_the_first_freeze_default_to_its_meaning() -> None:
    """A spec written before the fields existed (a stored experiment, a results file) means
    what it meant: any bump counts and releases need no new hit."""
    energy = EnergySpec()
    assert energy.release_facing_rad == math.pi
    assert energy.release_needs_new_hit is False
    assert PhysicsSpec().renew_each_period is False
    assert PhysicsSpec().side_push_mm == 0.0
    assert {
        "energy": {"release_facing_rad": math.pi, "release_needs_new_hit": False},
        "physics": {"renew_each_period": False, "side_push_mm": 0.0},
    } == GADANHO2003_ADDED


def test_gadanho2003_holds_the_calibrated_energy_values() -> None:
    energy = world_preset("gadanho2003").energy
    assert (energy.gain, energy.rear_threshold) == (0.05, 0.2)  # docs/calibration.md step 3


def test_the_default_world_is_the_third_calibration() -> None:
    """The default since EBII's Q-nets were recalibrated in it (docs/calibration.md §9)."""
    assert DEFAULT_WORLD == "gadanho2003v3"
    world = world_preset(DEFAULT_WORLD)
    assert world.energy.release_needs_new_hit and world.energy.release_facing_rad < math.pi
    assert world.physics.renew_each_period and world.physics.side_push_mm == 2.0


def test_world_presets_are_listed_and_unknown_names_explained() -> None:
    assert {"default", "michel", "gadanho2003", "gadanho2003v2", "gadanho2003v3"} <= set(
        WORLD_PRESETS
    )
    assert world_preset("default") == default_world()
    with pytest.raises(KeyError, match="unknown world 'nope'; known: default, gadanho2003"):
        world_preset("nope")
