"""Checkpoint bundles: every trial of a run (`alec run --save-checkpoint FILE`) in one .npz.

A bundle is a JSON `__meta__` entry — the controller's name, the experiment spec and the
periods each trial has recorded — and one checkpoint `t<index>` per trial. `alec run --resume`
continues from it; the live view (`alec live --bundle`) replays it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lab.runner import pack_arrays, unpack_arrays
from lab.spec import ExperimentSpec


class BundleError(ValueError):
    """A file that is not a checkpoint bundle."""


@dataclass(frozen=True)
class Bundle:
    """What a bundle holds."""

    controller: str
    """The name the run was made under (a preset name, or the spec's name)."""
    spec: ExperimentSpec
    checkpoints: dict[int, bytes]
    """Trial index → its last checkpoint."""
    periods: dict[int, list[dict[str, float]]]
    """Trial index → the indicators of every period it has recorded."""


def save_bundle(
    path: Path,
    exp: ExperimentSpec,
    name: str,
    periods: Sequence[tuple[int, list[dict[str, float]]]],
    checkpoints: Mapping[int, bytes],
) -> None:
    """Write a bundle: `periods` is (trial index, its period indicators) per trial."""
    meta = {
        "controller": name,
        "spec": exp.model_dump(mode="json"),
        "periods": {str(index): rows for index, rows in periods},
    }
    arrays = {f"t{i}": np.frombuffer(b, dtype=np.uint8) for i, b in checkpoints.items()}
    path.write_bytes(pack_arrays(meta, arrays))


def load_bundle(path: Path) -> Bundle:
    """Read a bundle; raises FileNotFoundError, or BundleError naming what is wrong."""
    data = path.read_bytes()
    try:
        meta, arrays = unpack_arrays(data)
        checkpoints = {int(n[1:]): a.tobytes() for n, a in arrays.items() if n.startswith("t")}
        spec = ExperimentSpec.model_validate(meta["spec"])
        periods = {int(k): v for k, v in meta.get("periods", {}).items()}
        return Bundle(str(meta.get("controller", "run")), spec, checkpoints, periods)
    except (ValueError, KeyError, OSError) as e:
        raise BundleError(str(e)) from e
