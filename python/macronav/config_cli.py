"""Command-line options derived from config dataclasses: one ``--field-name`` per field, its help text taken from the
``Attributes:`` section of the class docstring, so a setting is documented and defaulted in exactly one place.

Example::

    group = parser.add_argument_group("SAC")
    add_dataclass_options(group, SACConfig)
    ...
    sac = SACConfig(**dataclass_values(args, SACConfig))   # only the options the user gave
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import types
import typing
from typing import Any

_SCALARS = (bool, int, float, str)


def field_docs(cls: type) -> dict[str, str]:
    """``{field: help}`` from the ``Attributes:`` section of ``cls.__doc__`` (``name: text`` or ``a, b: text``
    lines, continuation lines indented deeper)."""
    doc = cls.__doc__ or ""
    if "Attributes:" not in doc:
        return {}
    docs: dict[str, str] = {}
    current: list[str] = []
    base_indent = None
    for line in doc.split("Attributes:", 1)[1].splitlines():
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        match = re.match(r"\s*([a-z_][a-z0-9_]*(?:\s*,\s*[a-z_][a-z0-9_]*)*)\s*:\s*(.*)", line)
        if match and (base_indent is None or indent <= base_indent):
            base_indent = indent
            current = [name.strip() for name in match.group(1).split(",")]
            for name in current:
                docs[name] = match.group(2).strip()
        elif current and base_indent is not None and indent > base_indent:
            for name in current:
                docs[name] += " " + line.strip()
        else:
            break
    return {k: v.replace("%", "%%") for k, v in docs.items()}


def _scalar_type(annotation: Any) -> type | None:
    """The scalar type of ``int``, ``float | None``, ... annotations (strings resolved); None for anything else."""
    if isinstance(annotation, str):
        names = {t.__name__: t for t in _SCALARS}
        parts = [p.strip() for p in annotation.split("|")]
        kinds = [names[p] for p in parts if p in names]
        return kinds[0] if len(kinds) == 1 and all(p in names or p == "None" for p in parts) else None
    if annotation in _SCALARS:
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        kinds = [a for a in typing.get_args(annotation) if a is not type(None)]
        return kinds[0] if len(kinds) == 1 and kinds[0] in _SCALARS else None
    return None


def _typed(kind: type, name: str):
    def parse(text: str):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--{name.replace('_', '-')} expects {kind.__name__}, got {text!r}") from None
    return parse


def add_dataclass_options(group, cls: type, *, skip: tuple[str, ...] = (), defaults: dict[str, Any] | None = None,
                          aliases: dict[str, list[str]] | None = None) -> list[str]:
    """Add ``--field-name`` for every scalar field of ``cls`` not in ``skip``; argparse defaults are ``None`` (the
    dataclass or ``defaults`` supply the value), shown in the help. Booleans get ``--x/--no-x``. Returns the field
    names added."""
    docs = field_docs(cls)
    defaults = defaults or {}
    aliases = aliases or {}
    added = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        kind = _scalar_type(f.type)
        if kind is None:
            continue
        default = defaults.get(f.name, f.default if f.default is not dataclasses.MISSING else None)
        help_text = docs.get(f.name, "")
        help_text = f"{help_text} (default: {default})" if help_text else f"default: {default}"
        flags = [f"--{f.name.replace('_', '-')}"] + aliases.get(f.name, [])
        if kind is bool:
            group.add_argument(*flags, dest=f.name, action=argparse.BooleanOptionalAction, default=None, help=help_text)
        else:
            group.add_argument(*flags, dest=f.name, type=_typed(kind, f.name), default=None,
                               metavar=kind.__name__.upper(), help=help_text)
        added.append(f.name)
    return added


def dataclass_values(args: argparse.Namespace, cls: type) -> dict[str, Any]:
    """The fields of ``cls`` the user set on the command line (argparse value not None)."""
    names = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in vars(args).items() if k in names and v is not None}
