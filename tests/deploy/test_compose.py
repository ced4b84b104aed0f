"""deploy/docker-compose.yml: valid, complete, and (where a Docker engine runs) healthy."""

from __future__ import annotations

import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
ONE_SHOT = {"seaweedfs-buckets"}  # runs to completion at each start; the others wait for it
EXPECTED = {"zenoh-edge", "zenoh-cloud", "seaweedfs", "seaweedfs-buckets", "cloud-gateway", "archiver", "trajectory-api", "rsu-bridge", "rsu-emulator", "edge-perception"}


def _console_scripts() -> set[str]:
    scripts: set[str] = set()
    for pyproject in REPO.glob("**/pyproject.toml"):
        if ".venv" in pyproject.parts:
            continue
        scripts |= set(tomllib.loads(pyproject.read_text()).get("project", {}).get("scripts", {}))
    return scripts


@pytest.fixture(scope="module")
def resolved(tmp_path_factory) -> dict:
    exe = shutil.which("docker-compose")
    if exe is None:
        pytest.skip("docker-compose is not installed (Debian package docker-compose); cannot validate the file")
    work = tmp_path_factory.mktemp("compose")
    shutil.copytree(DEPLOY, work / "deploy")
    shutil.copy(DEPLOY / ".env.example", work / "deploy" / ".env")
    out = subprocess.run([exe, "-f", str(work / "deploy" / "docker-compose.yml"), "config"],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert out.returncode == 0, out.stderr
    return yaml.safe_load(out.stdout)


def test_every_part_of_the_stack_is_there(resolved):
    assert set(resolved["services"]) == EXPECTED


def test_dockerfiles_and_entry_points_exist(resolved):
    scripts = _console_scripts()
    for name, svc in resolved["services"].items():
        if "build" in svc:
            dockerfile = REPO / svc["build"]["dockerfile"]
            assert dockerfile.is_file(), f"{name}: {dockerfile} missing"
            cmd = svc["command"]
            if cmd[:2] == ["python", "-m"]:
                module = REPO.glob(f"**/src/{cmd[2].replace('.', '/')}.py")
                assert any(".venv" not in m.parts for m in module), f"{name}: no module {cmd[2]}"
            else:
                assert cmd[0] in scripts, f"{name}: no console script {cmd[0]}"
                assert cmd[0] in dockerfile.read_text(), f"{name}: Dockerfile does not run {cmd[0]}"
        else:
            assert "image" in svc


def test_healthchecks_and_ordering(resolved):
    for name, svc in resolved["services"].items():
        if name in ONE_SHOT:
            assert svc.get("restart", "no") == "no", f"{name} must not restart: it is done when it exits"
        else:
            assert "healthcheck" in svc, f"{name} has no healthcheck"
        for dep, cond in svc.get("depends_on", {}).items():
            want = "service_completed_successfully" if dep in ONE_SHOT else "service_healthy"
            assert cond.get("condition") == want, f"{name} -> {dep}"
            assert dep in resolved["services"]


def test_the_cloud_services_start_after_their_buckets_exist(resolved):
    services = resolved["services"]
    for name in ("cloud-gateway", "archiver", "trajectory-api"):
        assert "seaweedfs-buckets" in services[name].get("depends_on", {}), name
    script = " ".join(services["seaweedfs-buckets"]["command"])
    for config in ("cloud-gateway", "archiver", "trajectory-api"):
        bucket = yaml.safe_load((DEPLOY / "config" / f"{config}.yaml").read_text())["s3"]["bucket"]
        assert bucket in script, f"{config} uses bucket {bucket!r}, which seaweedfs-buckets does not create"


def test_config_files_exist_and_no_secret_in_compose(resolved):
    raw = yaml.safe_load((DEPLOY / "docker-compose.yml").read_text())
    assert "change-me" not in (DEPLOY / "docker-compose.yml").read_text()
    for name, svc in raw["services"].items():
        for var, value in (svc.get("environment") or {}).items():
            assert str(value).startswith("${") and ":?" in str(value), f"{name}: {var} must come from deploy/.env"
    for name, svc in resolved["services"].items():
        for arg in svc.get("command", []):
            if isinstance(arg, str) and arg.startswith("/config/"):
                assert (DEPLOY / "config" / arg.removeprefix("/config/")).is_file(), f"{name}: {arg}"


def test_named_volumes_are_writable_by_the_image_user():
    """Docker creates a named volume's mount point as root unless the image has it: a service that
    runs as a non-root USER must make (and own) the folder in its Dockerfile, or it cannot write there."""
    raw = yaml.safe_load((DEPLOY / "docker-compose.yml").read_text())
    named = set(raw.get("volumes") or {})
    checked = 0
    for name, svc in raw["services"].items():
        if "build" not in svc:
            continue
        dockerfile = (REPO / svc["build"]["dockerfile"]).read_text()
        user = re.findall(r"^USER (\S+)", dockerfile, re.M)
        for mount in svc.get("volumes", []):
            source, target = mount.split(":")[:2]
            if source not in named or not user or user[-1].split(":")[0] in ("0", "root"):
                continue
            runs = [ln for ln in dockerfile.splitlines() if ln.startswith("RUN ") and f"mkdir -p {target}" in ln]
            owned = any(f"chown {user[-1]} {target}" in ln for ln in runs)
            assert owned, f"{name}: {target} is not made and owned by {user[-1]} in its Dockerfile"
            checked += 1
    assert checked >= 3  # the spools of the gateway, the archiver and the edge


def test_stack_comes_up_healthy_where_docker_runs():
    docker = pytest.importorskip("docker", reason="the docker SDK is not installed")
    try:
        client = docker.from_env()
        client.ping()
    except Exception as exc:  # no engine here: the usual case on these machines
        pytest.skip(f"no Docker engine reachable ({type(exc).__name__}); the stack test needs one")
    env = DEPLOY / ".env"
    if not env.exists():
        pytest.skip("deploy/.env is absent: copy .env.example and set real secrets first")
    compose = ["docker", "compose", "-f", str(DEPLOY / "docker-compose.yml"), "--env-file", str(env)]
    try:
        subprocess.run([*compose, "up", "-d", "--build", "--wait", "--wait-timeout", "300"], check=True, timeout=900)
        containers = client.containers.list(filters={"label": "com.docker.compose.project=deploy"})
        health = {c.name: c.attrs["State"].get("Health", {}).get("Status") for c in containers}
        assert health and all(s == "healthy" for s in health.values()), health
    finally:
        subprocess.run([*compose, "down", "-v"], timeout=300)
