"""The science installs alone: `pip install alec-lab` brings `sim`, `agent`, `lab` and the
`alec` commands that run them; the service, the live view and Ray are extras. A command whose
extra is missing says so in one line and exits 2."""

from __future__ import annotations

import email
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cli.errors import EXTRAS

ROOT = Path(__file__).resolve().parents[2]
BASE = {
    "numpy",
    "numba",
    "llvmlite",  # sim.chipmunk builds its Chipmunk calls with it
    "pymunk",
    "torch",
    "pydantic",
    "typer",
    "rich",
    "scipy",
    "matplotlib",
    "optuna",
}
"""The science's dependencies, optuna for `sweep --search` (plus httpx, the client of `alec import`
and `sweep --server`)."""
OPTIONAL = {
    "service": {"fastapi", "uvicorn", "sqlalchemy", "alembic", "pydantic-settings", "psycopg"},
    "live": {"viser"},
    "ray": {"ray"},
}
SCIENCE = ["run", "report", "compare", "verify", "presets", "bench", "reproduce", "sweep"]
ALL_EXTRAS = sorted(set().union(*EXTRAS.values()))


def alec(*args: str, blocked: list[str] = ALL_EXTRAS) -> subprocess.CompletedProcess[str]:
    """`alec ARGS` in a fresh interpreter in which none of `blocked` can be imported
    (`None` in `sys.modules`: `import fastapi` raises ModuleNotFoundError, as without the extra)."""
    wrapper = (
        "import sys\n"
        f"for m in {blocked!r}: sys.modules[m] = None\n"
        f"sys.argv = ['alec', *{list(args)!r}]\n"
        "from cli.main import app\n"
        "app()\n"
    )
    return subprocess.run(
        [sys.executable, "-c", wrapper],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_the_wheel_requires_only_the_science_without_extras(tmp_path: Path) -> None:
    uv = shutil.which("uv")
    if uv is None:
        pytest.skip("uv is not on PATH")
    subprocess.run(
        [uv, "build", "--wheel", "--quiet", "--out-dir", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("alec_lab-*.whl")
    with zipfile.ZipFile(wheel) as z:
        meta_name = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        meta = email.message_from_bytes(z.read(meta_name))
    base, by_extra = set(), {}
    for req in meta.get_all("Requires-Dist") or []:
        name = req.split(";")[0].split("[")[0].split("=")[0].split("<")[0].split(">")[0].strip()
        if "extra ==" in req:
            extra = req.split("extra ==")[1].strip().strip("'\"")
            by_extra.setdefault(extra, set()).add(name.lower())
        else:
            base.add(name.lower())
    assert base == BASE | {"httpx"}
    assert set(meta.get_all("Provides-Extra") or []) == set(OPTIONAL)
    for extra, names in OPTIONAL.items():
        assert names <= by_extra[extra], extra


@pytest.mark.parametrize("command", SCIENCE)
def test_science_commands_start_without_any_extra(command: str) -> None:
    res = alec(command, "--help")
    assert res.returncode == 0, res.stderr
    assert "Usage" in res.stdout


def test_a_run_and_the_presets_work_without_any_extra() -> None:
    res = alec("presets", "--json")
    assert res.returncode == 0, res.stderr
    assert any(p["name"] == "ebii" for p in json.loads(res.stdout))
    res = alec(
        "run",
        "--controller",
        "random",
        "--trials",
        "1",
        "--steps",
        "200",
        "--period",
        "100",
        "--json",
    )
    assert res.returncode == 0, res.stderr
    assert len(json.loads(res.stdout)["trials"]) == 1


@pytest.mark.parametrize(
    ("args", "blocked", "command", "extra"),
    [
        (["serve"], ALL_EXTRAS, "serve", "service"),
        (["token", "create", "--role", "submit"], ALL_EXTRAS, "token create", "service"),
        (["live"], ALL_EXTRAS, "live", "live"),
        (["serve", "--executor", "ray"], ["ray"], "serve --executor ray", "ray"),
    ],
)
def test_a_command_without_its_extra_says_which_in_one_line(
    args: list[str], blocked: list[str], command: str, extra: str
) -> None:
    res = alec(*args, blocked=blocked)
    assert res.returncode == 2, res.stderr
    assert res.stderr.splitlines() == [
        f"error: alec {command} needs the {extra} extra: pip install 'alec-lab[{extra}]'"
    ]
