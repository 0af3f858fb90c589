"""Strict TOML files of frozen dataclass sections: shared by scenarios (sim) and specs (design).

A file either states every key of every section, or starts with `extends = "defaults"` (the
dataclass defaults) or `extends = "other.toml"` (relative to the file; for a caller with
built-in files, a bare name that is no file beside it names a built-in) and states only what
differs. A missing key (without `extends`), an unknown or misspelled key, a wrong type or a
non-physical value raises the caller's error class, naming the file and the key.
"""
from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import field
from pathlib import Path
from typing import Any


def param(default, unit: str, doc: str, check: str = "", choices: tuple = ()):
    """A schema field: default, unit, one-line doc, and a check.

    Checks: "pos" > 0, "nonneg" >= 0, "finite" (any finite number), "int_pos" integer >= 1.
    Lists are tuples of numbers, each item checked.

    Parameters
    ----------
    default : float, int, str, bool or tuple
        Default value; its type is the key's type.
    unit : str
        Unit shown in the schema and in messages ("" for none).
    doc : str
        One-line meaning.
    check : str
        "pos", "nonneg", "finite", "int_pos" or "" (none).
    choices : tuple
        Allowed values; empty for any.

    Returns
    -------
    dataclasses.Field
        The field, with the rest in its metadata.
    """
    return field(default=default, metadata={"unit": unit, "doc": doc, "check": check, "choices": choices})


def sections_of(top_cls) -> dict[str, type]:
    """Section name -> section class of a top-level dataclass.

    Parameters
    ----------
    top_cls : type
        Dataclass whose fields are the sections (default factories).

    Returns
    -------
    dict of str to type
        The sections in field order.
    """
    return {f.name: f.default_factory for f in dataclasses.fields(top_cls)}


def load_sections(path: Path, top_cls, error_cls, what: str, builtin_dir: Path | None = None):
    """Read, merge (`extends`) and validate one file into an instance of `top_cls`.

    Parameters
    ----------
    path : Path
        The TOML file.
    top_cls : type
        Top-level dataclass (Spec, Scenario).
    error_cls : type
        Exception class raised for a bad file (SpecError, ScenarioError).
    what : str
        What the file is ("spec", "scenario"), for the messages.
    builtin_dir : Path, optional
        Folder of built-in files: `extends = "NAME"` (a bare name, with or without .toml) that
        is not a file beside the one extending it names NAME.toml there. None: paths only.

    Returns
    -------
    object
        An instance of `top_cls`.
    """
    sections = sections_of(top_cls)
    reader = _Reader(sections, error_cls, what, builtin_dir)
    data = reader.read_merged(Path(path), seen=())
    return top_cls(**{name: reader.build_section(path, name, cls, data.pop(name, None)) for name, cls in sections.items()})


def replace_sections(obj, **sections: dict):
    """A copy with some keys changed: replace_sections(s, load={"enabled": False}).

    Parameters
    ----------
    obj : object
        Instance of a top-level dataclass.
    **sections : dict
        Section name -> {key: value}.

    Returns
    -------
    object
        The copy (values not checked here).
    """
    new = {name: dataclasses.replace(getattr(obj, name), **keys) for name, keys in sections.items()}
    return dataclasses.replace(obj, **new)


def schema_markdown(top_cls, title: str, intro: list[str]) -> str:
    """The schema of a top-level dataclass as markdown: a table per section.

    Parameters
    ----------
    top_cls : type
        Top-level dataclass (Spec, Scenario).
    title : str
        The document's heading.
    intro : list of str
        Lines after the heading.

    Returns
    -------
    str
        Markdown with each key's unit, default and meaning.
    """
    lines = [f"# {title}", "", *intro, ""]
    for name, cls in sections_of(top_cls).items():
        lines += [f"## [{name}]", "", "| key | unit | default | meaning |", "|---|---|---|---|"]
        for fld in dataclasses.fields(cls):
            default = fld.default
            shown = list(default) if isinstance(default, tuple) else default
            lines.append(f"| `{fld.name}` | {fld.metadata['unit']} | `{shown!r}` | {fld.metadata['doc']} |")
        lines.append("")
    return "\n".join(lines)


def check_value(cls, name: str, value, error_cls, path, key: str):
    """Check one value as a file's value of `cls.name` is checked (type, list items, choices, limits).

    Parameters
    ----------
    cls : type
        Section dataclass (a scenario's Stage, say).
    name : str
        Field of `cls`; a KeyError if it has none.
    value : object
        The value, as TOML gives it (an int for a float key is converted).
    error_cls : type
        Exception class raised for a bad value.
    path : str or Path
        The file named in the message.
    key : str
        The key named in the message.

    Returns
    -------
    object
        The value as a loaded file holds it (float for a float key, tuple of floats for a list).
    """
    fld = {f.name: f for f in dataclasses.fields(cls)}[name]
    return _Reader({}, error_cls, "").check_value(path, key, fld, value)


def sections_toml(obj, header: str = "") -> str:
    """A top-level dataclass as a TOML file that states every key (loads back to an equal object).

    Parameters
    ----------
    obj : object
        Instance of a top-level dataclass of sections (Spec, Scenario).
    header : str
        Comment lines put first ("# " is added to each line).

    Returns
    -------
    str
        The TOML text: a table per section, every key in field order; floats as their shortest
        round-tripping repr, so each value loads back bit for bit.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    for name in sections_of(type(obj)):
        section = getattr(obj, name)
        lines += ["", f"[{name}]"]
        for fld in dataclasses.fields(section):
            lines.append(f"{fld.name} = {_toml_value(getattr(section, fld.name))}")
    return "\n".join(lines).lstrip("\n") + "\n"


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf"))
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")


class _Reader:
    def __init__(self, sections, error_cls, what, builtin_dir=None):
        self.sections, self.error, self.what, self.builtin_dir = sections, error_cls, what, builtin_dir

    def defaults_as_dict(self) -> dict[str, dict[str, Any]]:
        return {name: dataclasses.asdict(cls()) for name, cls in self.sections.items()}

    def read_merged(self, path: Path, seen: tuple) -> dict:
        if path in seen:
            raise self.error(f"{path}: 'extends' forms a cycle")
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise self.error(f"{path}: no such {self.what} file") from None
        except tomllib.TOMLDecodeError as err:
            raise self.error(f"{path}: not valid TOML: {err}") from None
        base_name = data.pop("extends", None)
        for key, value in data.items():
            if key not in self.sections:
                raise self.error(f"{path}: unknown section or key '{key}' (known: extends, {', '.join(self.sections)})")
            if not isinstance(value, dict):
                raise self.error(f"{path}: '{key}' must be a table [{key}]")
        if base_name is None:
            return data
        if not isinstance(base_name, str):
            raise self.error(f"{path}: 'extends' must be a string")
        if base_name == "defaults":
            base = self.defaults_as_dict()
        else:
            base = self.read_merged(self.base_path(path, base_name), seen + (path,))
        for key, table in data.items():
            self.reject_unknown(path, key, self.sections[key], table)
            base.setdefault(key, {}).update(table)
        return base


    def base_path(self, path: Path, base_name: str) -> Path:
        """The file `extends = base_name` names: a file beside `path` first; else, for a bare name
        (no slash; with or without .toml), the built-in file of that name (if the caller has them)."""
        beside = (path.parent / base_name).resolve()
        if beside.exists() or self.builtin_dir is None or "/" in base_name or "\\" in base_name:
            return beside
        stem = base_name.removesuffix(".toml")
        builtin = (self.builtin_dir / f"{stem}.toml").resolve()
        if stem and builtin.is_file():
            return builtin
        names = ", ".join(["defaults", *sorted(p.stem for p in self.builtin_dir.glob("*.toml"))])
        raise self.error(f"{path}: 'extends' names {base_name!r}: no such {self.what} file beside it ({beside}) and no built-in "
                         f"{self.what} of that name (built-in: {names})")

    def reject_unknown(self, path, section, cls, table):
        known = {f.name for f in dataclasses.fields(cls)}
        for key in table:
            if key not in known:
                raise self.error(f"{path}: unknown key '{section}.{key}' (known: {', '.join(sorted(known))})")


    def build_section(self, path, section, cls, table):
        if table is None:
            raise self.error(f"{path}: missing section [{section}]")
        self.reject_unknown(path, section, cls, table)
        values = {}
        for fld in dataclasses.fields(cls):
            key = f"{section}.{fld.name}"
            if fld.name not in table:
                raise self.error(f"{path}: missing key '{key}' ({fld.metadata['doc']})")
            values[fld.name] = self.check_value(path, key, fld, table[fld.name])
        return cls(**values)


    def check_value(self, path, key, fld, value):
        expected = type(fld.default)
        unit = f" [{fld.metadata['unit']}]" if fld.metadata["unit"] else ""
        where = f"{path}: '{key}'{unit}"
        if expected is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if expected is tuple:
            if not isinstance(value, (list, tuple)):
                raise self.error(f"{where} must be a list of numbers, got {value!r}")
            items = []
            for item in value:
                if isinstance(item, bool) or not isinstance(item, (int, float)):
                    raise self.error(f"{where} must be a list of numbers, got {value!r}")
                items.append(float(item))
            for item in items:
                self.check_number(where, fld.metadata["check"], item)
            return tuple(items)
        if not isinstance(value, expected) or (expected is not bool and isinstance(value, bool)):
            raise self.error(f"{where} must be of type {expected.__name__}, got {value!r}")
        if fld.metadata["choices"] and value not in fld.metadata["choices"]:
            raise self.error(f"{where} must be one of {list(fld.metadata['choices'])}, got {value!r}")
        if expected in (int, float):
            self.check_number(where, fld.metadata["check"], value)
        return value


    def check_number(self, where, check, value):
        if not math.isfinite(value):
            raise self.error(f"{where} must be finite, got {value!r}")
        if check == "pos" and not value > 0:
            raise self.error(f"{where} must be > 0, got {value!r}")
        if check == "nonneg" and value < 0:
            raise self.error(f"{where} must be >= 0, got {value!r}")
        if check == "int_pos" and value < 1:
            raise self.error(f"{where} must be >= 1, got {value!r}")
