"""Jinja rendering of the templates in quadgen.codegen.emit.templates (deterministic, strict).

A user's folder of templates (`--templates DIR`, or the config's [emit] templates) is searched
first: a file there with a bundled template's name replaces it, every other template stays the
bundled one (docs/extending.md lists the variables each template receives)."""
from __future__ import annotations

import hashlib
from functools import lru_cache
from importlib import resources
from pathlib import Path

import jinja2

from quadgen.errors import ConfigError, EmitError

_OVERRIDE: list[Path] = []


def bundled_dir() -> Path:
    return Path(str(resources.files("quadgen.codegen.emit.templates")))


def bundled_names() -> list[str]:
    return sorted(p.name for p in bundled_dir().iterdir() if p.suffix == ".j2")


def check_templates(folder: str | Path, what: str | None = None) -> Path:
    """`folder` as a Path if it can replace bundled templates. ConfigError, its message starting
    with `what` (default "--templates <folder>"), if it is not a folder or holds a .j2 file that is
    no quadgen template (a misspelt name would otherwise be ignored without a word)."""
    folder = Path(folder)
    what = what or f"--templates {folder}"
    if not folder.is_dir():
        raise ConfigError(f"{what}: no such folder; give a folder of .j2 templates")
    known = set(bundled_names())
    for path in sorted(folder.iterdir()):
        if path.suffix == ".j2" and path.name not in known:
            raise ConfigError(f"{what}: {path.name} is not a quadgen template "
                              f"(the bundled ones: {', '.join(sorted(known))})")
    return folder


def use_templates(folder: str | Path | None, what: str | None = None) -> None:
    """Search `folder` before the bundled templates (None: the bundled ones only); check_templates
    refuses a folder that cannot (`what` names where it was given)."""
    _OVERRIDE.clear()
    environment.cache_clear()
    if folder is None:
        return
    _OVERRIDE.append(check_templates(folder, what))


def override_digest() -> bytes:
    """The user's templates' names and contents (the fixed-point cache's key includes them)."""
    h = hashlib.sha256()
    for folder in _OVERRIDE:
        for path in sorted(folder.iterdir()):
            if path.suffix == ".j2":
                h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.digest()


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    loaders = [jinja2.FileSystemLoader(str(d)) for d in _OVERRIDE] + [jinja2.FileSystemLoader(str(bundled_dir()))]
    return jinja2.Environment(
        loader=jinja2.ChoiceLoader(loaders),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def render(template: str, **context) -> str:
    try:
        return environment().get_template(template).render(**context)
    except jinja2.TemplateError as exc:
        if not _OVERRIDE:
            raise
        where = next((str(d / template) for d in _OVERRIDE if (d / template).exists()), template)
        line = f":{exc.lineno}" if getattr(exc, "lineno", None) else ""
        raise EmitError(f"template {where}{line}: {type(exc).__name__}: {' '.join(str(exc).split())}") from None
