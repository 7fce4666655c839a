"""One way to turn YAML into validated dataclasses, for every config in the product.

It lives in `devices/` because that is the bottom of the import chain (app -> feedback ->
assist -> devices): camera profiles, label sets, walk metadata and, later, feedback profiles
all use it. A field's `metadata` may carry `range=(lo, hi)`, `choices=(...)` and `unit="m"`;
an unknown key, a wrong type or a value out of range raises `ConfigError` naming the source
file, the dotted field path, the value found and what was expected.
"""

from __future__ import annotations

import copy
import dataclasses
import stat
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A config file or mapping does not match its schema. The message is one line for people."""


def spec(
    *,
    default: Any = dataclasses.MISSING,
    range: tuple[float, float] | None = None,
    choices: tuple[Any, ...] | None = None,
    unit: str = "",
    label: str = "",
) -> Any:
    """A dataclass field with validation metadata (range, choices, unit) and, for fields a
    person edits in a form, a short `label`."""
    meta = {"range": range, "choices": choices, "unit": unit, "label": label}
    if isinstance(default, list | dict) or (
        dataclasses.is_dataclass(default) and getattr(default, "__hash__", None) is None
    ):
        value = default
        return dataclasses.field(default_factory=lambda: copy.deepcopy(value), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def from_dict(cls: type[T], data: Any, source: str, path: str = "") -> T:
    """Build dataclass `cls` from a mapping, validating keys, types and ranges."""
    where = path or "top level"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: {where}: expected a mapping, found {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ConfigError(
            f"{source}: unknown key '{_join(path, str(unknown[0]))}'; "
            f"expected one of: {', '.join(fields)}"
        )
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        key_path = _join(path, name)
        if name not in data:
            has_default = (
                f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
            )
            if not has_default:
                raise ConfigError(f"{source}: missing required key '{key_path}'")
            continue
        value = _convert(hints[name], data[name], source, key_path)
        _check(f, value, source, key_path)
        kwargs[name] = value
    return cls(**kwargs)


MAX_YAML_ALIASES = 100  # a config needs a few; a billion-laughs file has thousands
MAX_YAML_BYTES = 4 * 1024 * 1024


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that refuses more than MAX_YAML_ALIASES aliases (a YAML 'alias bomb' nests
    references that expand exponentially once the data is walked or dumped)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.aliases_seen = getattr(self, "aliases_seen", 0) + 1
            if self.aliases_seen > MAX_YAML_ALIASES:
                raise yaml.YAMLError(f"more than {MAX_YAML_ALIASES} aliases")
        return super().compose_node(parent, index)


def read_text_file(
    path: Path,
    error: type[Exception] = ConfigError,
    kind: str = "YAML",
    limit: int = MAX_YAML_BYTES,
) -> str:
    """A small UTF-8 text file (a config, a walk's CSV); every way it can be unreadable is one
    `error` naming the file: missing, a folder, not a regular file, too large, not UTF-8."""
    try:
        st = path.stat()
        if stat.S_ISDIR(st.st_mode):
            raise error(f"{path}: is a folder, expected a {kind} file")
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{path}: not a regular file (a device or pipe?); expected a {kind} file")
        if st.st_size > limit:
            raise error(f"{path}: larger than {limit // 1024 // 1024} MiB; not a {kind} file")
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file (expected UTF-8 {kind})") from None
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror or exc})") from None


def read_yaml(path: Path | str, error: type[Exception] = ConfigError) -> Any:
    """Parse a YAML file safely; every way it can be unreadable is one `error` naming the file
    (missing, a folder, not UTF-8 text, too large, not valid YAML, too many aliases)."""
    path = Path(path)
    return parse_yaml(read_text_file(path, error), str(path), error)


def parse_yaml(text: str, source: str, error: type[Exception] = ConfigError) -> Any:
    """YAML text from `source` (a file name) parsed safely, as `read_yaml` does."""
    try:
        return yaml.load(text, Loader=_BoundedLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" (line {mark.line + 1})" if mark is not None else ""
        raise error(
            f"{source}: not valid YAML{line}: {getattr(exc, 'problem', None) or exc}"
        ) from None


def load_yaml(path: Path | str, cls: type[T]) -> T:
    """Read a YAML file into dataclass `cls`; errors name the file."""
    data = read_yaml(path)
    return from_dict(cls, data if data is not None else {}, str(path))


def shipped_path(name_or_path: str, folder: Path, what: str) -> Path:
    """A YAML path as given, or the shipped `folder/NAME.yaml`; an unknown name lists the known."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        return path
    path = folder / f"{name_or_path}.yaml"
    if not path.exists():
        known = sorted(p.stem for p in folder.glob("*.yaml"))
        raise ConfigError(f"unknown {what} '{name_or_path}'; shipped: {', '.join(known)}")
    return path


def to_dict(obj: Any) -> Any:
    """A dataclass as plain YAML-ready values (tuples become lists)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, list | tuple):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _describe(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _convert(tp: Any, value: Any, source: str, path: str) -> Any:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        options = get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(option, value, source, path)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(
            errors[0]
            if len(errors) == 1
            else f"{source}: '{path}' = {value!r}: "
            f"expected {' or '.join(_describe(o) for o in options)}"
        )
    if origin is typing.Literal:
        if value not in get_args(tp):
            raise ConfigError(f"{source}: '{path}' = {value!r}: expected one of {get_args(tp)}")
        return value
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, source, path)  # type: ignore[arg-type]
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{source}: '{path}': expected a list, found {value!r}")
        args = get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(
                    f"{source}: '{path}': expected {len(args)} values, found {len(value)}"
                )
            return tuple(
                _convert(a, v, source, f"{path}[{i}]")
                for i, (a, v) in enumerate(zip(args, value, strict=True))
            )
        item = args[0] if args else Any
        items = [_convert(item, v, source, f"{path}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{source}: '{path}': expected a mapping, found {value!r}")
        _, vt = get_args(tp) or (Any, Any)
        return {str(k): _convert(vt, v, source, _join(path, str(k))) for k, v in value.items()}
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: '{path}' = {value!r}: expected true or false")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{source}: '{path}' = {value!r}: expected a number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: '{path}' = {value!r}: expected a whole number")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: '{path}' = {value!r}: expected text")
        return value
    return value


def _check(f: dataclasses.Field[Any], value: Any, source: str, path: str) -> None:
    lo_hi = f.metadata.get("range")
    unit = f.metadata.get("unit") or ""
    values = value if isinstance(value, tuple | list) else (value,)
    if lo_hi is not None:
        lo, hi = lo_hi
        for v in values:
            if isinstance(v, int | float) and not lo <= v <= hi:
                u = f" {unit}" if unit else ""
                raise ConfigError(
                    f"{source}: '{path}' = {value!r}{u} is out of range; allowed {lo} to {hi}{u}"
                )
    choices = f.metadata.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{source}: '{path}' = {value!r}: expected one of {list(choices)}")


def field_comments(cls: type) -> dict[str, str]:
    """The comment lines written just above each field of dataclass `cls` in its source (the
    schema's own documentation: '# Warn of curbs ... closer than this.' above `warn_m`), joined
    into one line per field; fields without a comment are absent."""
    import inspect

    try:
        lines = inspect.getsource(cls).splitlines()
    except (OSError, TypeError):
        return {}
    names = {f.name for f in dataclasses.fields(cls)}
    out: dict[str, str] = {}
    pending: list[str] = []
    for line in lines:
        text = line.strip()
        if text.startswith("#"):
            pending.append(text.lstrip("#").strip())
            continue
        name = text.split(":", 1)[0].strip()
        if name in names and pending:
            out[name] = " ".join(pending)
        pending = []
    return out


def describe(cls: type, path: str = "") -> list[dict[str, Any]]:
    """Every field of dataclass `cls` as plain data for a form: dotted `path`, `type` (bool,
    int, float, str, or group for a nested dataclass with its own `fields`), `default`, `range`,
    `choices`, `unit`, `label` (the spec's, else the name in words) and `help` (the field's
    source comment)."""
    hints = get_type_hints(cls)
    docs = field_comments(cls)
    out: list[dict[str, Any]] = []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        key = _join(path, f.name)
        default: Any = None
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        label = f.metadata.get("label") or f.name.replace("_", " ").capitalize()
        item: dict[str, Any] = {
            "name": f.name,
            "path": key,
            "label": label,
            "help": docs.get(f.name, ""),
        }
        if dataclasses.is_dataclass(tp):
            item["type"] = "group"
            item["fields"] = describe(tp, key)  # type: ignore[arg-type]
        else:
            item["type"] = _describe(tp)
            item["default"] = to_dict(default)
            lo_hi = f.metadata.get("range")
            item["range"] = list(lo_hi) if lo_hi is not None else None
            choices = f.metadata.get("choices")
            item["choices"] = list(choices) if choices is not None else None
            item["unit"] = f.metadata.get("unit") or ""
        out.append(item)
    return out
