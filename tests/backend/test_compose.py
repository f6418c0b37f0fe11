"""docker-compose.yml and the Dockerfile agree with the CLI and the Settings: every ALEC_*
variable is a Settings field, every command is a real `alec` command with real options."""

from __future__ import annotations

import re
import shlex
from pathlib import Path
from typing import Any

import typer
import yaml

from backend.settings import Settings
from cli.serve import register

ROOT = Path(__file__).resolve().parents[2]
COMPOSE: dict[str, Any] = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
SERVICES: dict[str, Any] = COMPOSE["services"]
FIELDS = {f"ALEC_{name.upper()}" for name in Settings.model_fields}


def _cli() -> Any:
    """The click group of the commands `cli.serve` registers."""
    app = typer.Typer()
    register(app)
    return typer.main.get_command(app)


def _command(service: dict[str, Any]) -> list[str]:
    cmd = service["command"]
    return shlex.split(cmd) if isinstance(cmd, str) else list(cmd)


def test_the_services_exist_with_their_profiles() -> None:
    assert {"api", "postgres", "ray-head", "ray-worker"} <= set(SERVICES)
    assert "profiles" not in SERVICES["api"]  # `docker compose up` starts the API
    for name in ("ray-head", "ray-worker"):
        assert "ray" in SERVICES[name]["profiles"]
    assert "postgres" in SERVICES["postgres"]["profiles"]


def test_every_alec_variable_is_a_settings_field() -> None:
    for name, service in SERVICES.items():
        for var in service.get("environment", {}):
            if var.startswith("ALEC_"):
                assert var in FIELDS, f"{name}: {var} is not a Settings field"
    dockerfile = (ROOT / "Dockerfile").read_text()
    for var in re.findall(r"\b(ALEC_[A-Z_]+)=", dockerfile):
        if var != "ALEC_PYTHON":  # the frontend build's interpreter, not a service setting
            assert var in FIELDS, f"Dockerfile: {var} is not a Settings field"


def test_the_api_keeps_sqlite_on_a_volume() -> None:
    api = SERVICES["api"]
    env = api["environment"]
    assert "ALEC_DATABASE_URL" not in env  # SQLite under the data dir
    mounts = {v.split(":")[1] for v in api["volumes"]}
    assert env["ALEC_DATA_DIR"] in mounts
    assert any(v.split(":")[0] in COMPOSE["volumes"] for v in api["volumes"])


def test_commands_are_real_cli_commands_with_real_options() -> None:
    cli = _cli()
    for name, service in SERVICES.items():
        if "command" not in service or _command(service)[0] != "alec":
            continue
        argv = _command(service)[1:]
        sub = cli.commands[argv[0]]
        options = {opt for p in sub.params for opt in p.opts}
        for arg in argv[1:]:
            if arg.startswith("--"):
                assert arg.split("=")[0] in options, f"{name}: unknown option {arg}"
        sub.make_context(argv[0], argv[1:])  # parses (choices, types)


def test_cli_options_are_settings_fields() -> None:
    serve = _cli().commands["serve"]
    for param in serve.params:
        if param.name not in ("demo", "import_results", "help"):  # start-up actions, not settings
            assert f"ALEC_{str(param.name).upper()}" in FIELDS, param.name


def test_executor_and_ports_are_consistent() -> None:
    ray_api = SERVICES["api-ray"]
    assert ray_api["environment"]["ALEC_EXECUTOR"] == "ray"
    assert "RAY_ADDRESS" in ray_api["environment"]
    for name, service in SERVICES.items():
        env = service.get("environment", {})
        if "ALEC_PORT" in env:
            published = [p.split(":")[-1] for p in service.get("ports", [])]
            assert env["ALEC_PORT"] in published, name
            assert env.get("ALEC_HOST") == "0.0.0.0", f"{name} must listen beyond loopback"
