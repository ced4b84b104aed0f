"""Configuration errors that name the file, the field and the fix (and never need a traceback)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

T = TypeVar("T", bound=BaseModel)


class ConfigError(Exception):
    """A configuration that cannot be used. ``str()`` is one message meant for a person."""

    def __init__(self, file: Path | str, field: str, problem: str, fix: str) -> None:
        self.file, self.field, self.problem, self.fix = str(file), field, problem, fix
        super().__init__(f"{self.file}: {field}: {problem}. Fix: {fix}")


def _fix_for(error: dict[str, Any]) -> str:
    kind = error.get("type", "")
    if kind == "missing":
        return "add this field"
    if kind == "extra_forbidden":
        return "remove this field or check its spelling"
    if "ctx" in error and "expected" in error["ctx"]:
        return f"use one of {error['ctx']['expected']}"
    return "correct the value as described"


def validation_to_config_error(path: Path | str, exc: ValidationError) -> ConfigError:
    """The first pydantic error as a ConfigError (field as a dotted path with [indices])."""
    err = exc.errors()[0]
    field = ""
    for part in err.get("loc", ()):
        field += f"[{part}]" if isinstance(part, int) else (f".{part}" if field else str(part))
    extra = f" ({len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
    return ConfigError(path, field or "<root>", f"{err['msg']}{extra}", _fix_for(dict(err)))


def read_config_text(path: Path, missing: str = "file not found", fix: str = "check the path") -> str:
    """The UTF-8 text of a configuration file; a missing, unreadable or non-UTF-8 file is a ConfigError.

    ``missing`` and ``fix`` say what a missing file means for this kind of file.
    """
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(path, "<file>", missing, fix) from None
    except OSError as exc:  # a folder, no permission, an I/O error: all refused the same way
        raise ConfigError(path, "<file>", f"cannot read ({exc.strerror or exc})", "point at a readable file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(path, "<file>", f"not UTF-8 text (byte {exc.start})", "save the file as UTF-8") from None


def env_overrides(prefix: str, environ: dict[str, str]) -> dict[str, Any]:
    """``PREFIX_A__B=v`` -> ``{"a": {"b": v}}``.

    Values stay strings (the model coerces "8080" to an int field, and a numeric-looking secret stays
    a string); a value that starts with ``[`` or ``{`` is parsed as JSON/YAML for list and mapping
    fields. This is how deployments pass secrets (docker compose) without writing them into the YAML.
    """
    tree: dict[str, Any] = {}
    for name, raw in environ.items():
        if not name.startswith(prefix) or name == prefix:
            continue
        parts = name[len(prefix):].lower().split("__")
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        value: Any = raw
        if raw.lstrip()[:1] in ("[", "{"):
            try:
                value = yaml.safe_load(raw)
            except yaml.YAMLError:
                value = raw
        node[parts[-1]] = value
    return tree


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_yaml_model(
    path: Path | str,
    model: type[T],
    context: dict[str, Any] | None = None,
    env_prefix: str | None = None,
    environ: dict[str, str] | None = None,
) -> T:
    """Read a YAML file into ``model``; every failure becomes a ConfigError.

    With ``env_prefix`` (e.g. ``"MSIGHT_CLOUD_GATEWAY_"``), environment variables override the
    file's fields, nested with ``__``.
    """
    path = Path(path)
    text = read_config_text(path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "<yaml>"
        raise ConfigError(path, where, "not valid YAML", "fix the YAML syntax") from None
    if not isinstance(data, dict):
        raise ConfigError(path, "<root>", "expected a mapping at the top level", "write key: value pairs")
    if env_prefix:
        import os

        data = _merge(data, env_overrides(env_prefix, dict(os.environ if environ is None else environ)))
    try:
        return model.model_validate(data, context=context)
    except ValidationError as exc:
        raise validation_to_config_error(path, exc) from None
