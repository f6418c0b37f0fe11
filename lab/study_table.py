"""A study's table as markdown, and the generated blocks of a document that hold such tables.

`render_table` turns a study document (what `alec sweep --out` writes, `lab.study.write_study`)
into one markdown table: a row per setting with its varied values, each indicator's mean ± 95 %
CI over trials in the summary window and, in parentheses, the paper's verdict (RANOVA + §5.3)
against the study's baseline. `replace_blocks` rewrites every block

    <!-- study: NAME [indicators=energy,collisions] -->
    … generated text …
    <!-- /study -->

of a markdown text with what `render(name, options)` returns; a block marked `pending` keeps its
text until `settle` drops the mark. Pure: no files, no runs (`alec calibration` does those).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from lab.study import short_names, value_text

COLUMNS: Final = ("energy", "collisions", "reinforcement", "distance")
"""The indicators a table shows by default, in this order (those the study recorded)."""
HEADINGS: Final = {"collisions": "collisions %"}
DECIMALS: Final = {"energy": 3, "reinforcement": 3, "collisions": 2, "distance": 2}
PENDING: Final = "pending"
"""The option of a block whose study has not been regenerated: its text is left as it is."""

BLOCK: Final = re.compile(
    r"^<!-- study: (?P<name>[\w.-]+)(?P<options>(?: [\w-]+(?:=[\w.,-]+)?)*) -->\n"
    r"(?P<body>.*?)^<!-- /study -->$",
    re.MULTILINE | re.DOTALL,
)


class BlockError(ValueError):
    """A generated block that cannot be rendered: the message names the block."""


@dataclass(frozen=True)
class Block:
    """One generated block of a document."""

    name: str
    """The study's name: `docs/calibration/NAME.study.json`, say."""
    options: Mapping[str, str]
    """`key=value` words of the opening marker (a bare word maps to '')."""
    body: str
    """The text between the markers."""


def _options(text: str) -> dict[str, str]:
    out = {}
    for word in text.split():
        key, _, value = word.partition("=")
        out[key] = value
    return out


def blocks(text: str) -> list[Block]:
    """The generated blocks of a markdown text, in order."""
    return [Block(m["name"], _options(m["options"]), m["body"]) for m in BLOCK.finditer(text)]


def replace_blocks(text: str, render: Callable[[str, Mapping[str, str]], str]) -> str:
    """`text` with every block's body replaced by `render(name, options)` (a pending block
    keeps its body); the markers stay."""

    def one(m: re.Match[str]) -> str:
        options = _options(m["options"])
        if PENDING in options:
            return m[0]
        body = render(m["name"], options).rstrip("\n") + "\n"
        return f"<!-- study: {m['name']}{m['options']} -->\n{body}<!-- /study -->"

    return BLOCK.sub(one, text)


def settle(text: str, name: str) -> str:
    """`text` with the `pending` option dropped from NAME's block (its study has results now)."""

    def one(m: re.Match[str]) -> str:
        if m["name"] != name:
            return m[0]
        words = [w for w in m["options"].split() if w != PENDING]
        head = " ".join([f"<!-- study: {name}", *words]) + " -->"
        return head + m[0][m[0].index("\n") :]

    return BLOCK.sub(one, text)


def _number(x: float, decimals: int) -> str:
    return f"{x:.{decimals}f}".replace("-", "−")


def _cell(cell: Mapping[str, Any] | None, name: str, verdict: str | None) -> str:
    if cell is None or cell.get("mean") is None:
        return "—"
    d = DECIMALS.get(name, 3)
    text = _number(cell["mean"], d)
    if cell.get("ci95") is not None:
        text += f" ± {_number(cell['ci95'], d)}"
    return text + (f" ({verdict})" if verdict else "")


def _varied(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The value paths of the settings, in order, without those every setting gives alike (all
    of them when there is one setting)."""
    members = [r for r in rows if r.get("baseline") is None]
    paths = list(dict.fromkeys(p for r in members for p in r["values"]))
    if len(members) < 2:
        return paths
    return [p for p in paths if len({value_text(r["values"].get(p)) for r in members}) > 1]


def _steps(n: int) -> str:
    return f"{n:,}"


def render_table(
    doc: Mapping[str, Any], *, indicators: Sequence[str] | None = None, source: str = ""
) -> str:
    """The markdown of a study document: a caption with `source` (markdown naming where the
    document lies) and the protocol, then the table. `indicators` picks and orders the
    columns (default: `COLUMNS` the study recorded); one no row has is a BlockError."""
    study, rows = doc["study"], doc["settings"]
    recorded = {n for r in rows for n in r["indicators"]}
    names = list(indicators) if indicators else [n for n in COLUMNS if n in recorded]
    unknown = [n for n in names if n not in recorded]
    if unknown:
        raise BlockError(f"{study['name']}: no setting records {', '.join(unknown)}")
    paths = _varied(rows)
    shorts = short_names(paths)
    base = study["base"]
    window = doc["summary_periods"]
    baselines = study.get("baselines") or []
    caption = (
        f"{base['trials']} trials × {_steps(base['steps'])} steps (seed {base['seed']}), "
        f"mean ± 95 % CI over trials of the last {window} period(s) of "
        f"{_steps(base['period'])} steps"
    )
    if baselines:
        caption += f"; in parentheses the verdict (RANOVA + §5.3) against {baselines[0]}"
    where = f"{source}: " if source else ""
    lines = [
        "<!-- generated: change the study file and rerun it, not this table -->",
        f"_{where}{caption}._",
        "",
        "| " + " | ".join(["controller", *shorts, *(HEADINGS.get(n, n) for n in names)]) + " |",
        "|" + "---|" * (1 + len(shorts) + len(names)),
    ]
    for r in rows:
        label = study["base_label"] if r.get("baseline") is None else f"{r['baseline']} (baseline)"
        values = ["—" if p not in r["values"] else value_text(r["values"][p]) for p in paths]
        verdicts = r.get("verdicts") or {}
        cells = [_cell(r["indicators"].get(n), n, verdicts.get(n)) for n in names]
        lines.append("| " + " | ".join([label, *values, *cells]) + " |")
    return "\n".join(lines) + "\n"
