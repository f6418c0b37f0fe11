"""Write the first calibration's values of controller fields added later into the committed
`gadanho2003` results files, so that their spec still says what was run.

The files were made before `BehaviourSpec.avoid_clear`, `BehaviourSpec.avoid_still_below` and
`GoalSpec.light_min_history` existed; those fields' defaults are now the second calibration's
(docs/calibration.md §6). Stating the old values makes every file rerun bit for bit
(tests/lab/test_reproduction_data.py). Idempotent: a value already stated is kept. Only the spec
blocks change; no indicator is touched.

.venv/bin/python scripts/migrate_results.py results/gadanho2003-20x3000000
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path
from typing import Any

from lab.reproduce import write_doc

FIRST_CALIBRATION: dict[str, dict[str, Any]] = {
    "behaviours": {"avoid_clear": "forward", "avoid_still_below": 0.05},
    "goal": {"light_min_history": 1},
}
"""Per controller block, the values that mean what the code meant when the files were made."""


def migrate(path: Path) -> bool:
    doc = json.loads(gzip.decompress(path.read_bytes()))
    controller = doc["spec"]["controller"]
    before = json.dumps(controller, sort_keys=True)
    for block, values in FIRST_CALIBRATION.items():
        controller[block] = {**values, **controller[block]}
    if json.dumps(controller, sort_keys=True) == before:
        return False
    write_doc(path, doc)
    return True


if __name__ == "__main__":
    for root in sys.argv[1:]:
        for path in sorted(Path(root).rglob("*.json.gz")):
            print(f"{path}: {'migrated' if migrate(path) else 'unchanged'}")
