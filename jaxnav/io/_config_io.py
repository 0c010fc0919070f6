"""Reading and writing the KF-GINS YAML configuration (:class:`~jaxnav.io.NavConfig`).

The schema (kinds, required keys, units) is the field table :mod:`jaxnav.io._fields`.
Parsing is PyYAML's safe loader, extended to read ``1e-5``
(no decimal point) as a number, as yaml-cpp does, and to reject duplicate keys.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import yaml

from ._atomic import atomic_write
from ._config import FILTERS, GNSS_FORMATS, IMU_FORMATS, ImuNoise, NavConfig
from ._fields import FIELDS, NOISE_FIELDS

__all__ = ["load_config", "write_config"]

# key: (kind, required, units/meaning), from the field table. The units double as comments in
# written files and are quoted in error messages.
SCHEMA: dict[str, tuple[str, bool, str]] = {f.key: (f.kind, f.required, f.note) for f in FIELDS}
NOISE_SCHEMA: dict[str, tuple[str, bool, str]] = {f.key: (f.kind, f.required, f.note) for f in NOISE_FIELDS}
_EXPECTED = {
    "path": "a path (a string)",
    "columns": "a whole number >= 7",
    "positive": "a positive number",
    "nonneg": "a non-negative number",
    "number": "a number",
    "vec3": "a list of 3 numbers",
    "std3": "a list of 3 non-negative numbers",
    "pos3": "a list of 3 positive numbers",
    "pos2": "a list of 2 positive numbers",
    "heading": "one of course, search",
    "motionsemantics": "one of jaxnav, gnss-ins-sim",
    "bool": "true or false",
    "filter": "one of " + ", ".join(FILTERS),
    "imuformat": "one of " + ", ".join(IMU_FORMATS),
    "gnssformat": "one of " + ", ".join(GNSS_FORMATS),
    "decimate": "a whole number >= 1",
    "probability": "a number in [0, 1)",
    "mapping": "a mapping of " + ", ".join(NOISE_SCHEMA),
}


class _Loader(yaml.SafeLoader):
    """Safe loader that also reads ``1e-5`` as a float and rejects duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9]+(?:\.[0-9]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _valid(kind: str, v: Any) -> bool:
    if kind in ("vec3", "std3", "pos3", "pos2"):
        ok = isinstance(v, list) and len(v) == (2 if kind == "pos2" else 3) and all(_is_number(x) for x in v)
        return ok and (kind == "vec3" or (min(v) >= 0 if kind == "std3" else min(v) > 0))
    checks = {
        "path": lambda: isinstance(v, str) and v.strip() != "",
        "columns": lambda: _is_number(v) and float(v).is_integer() and v >= 7,
        "positive": lambda: _is_number(v) and v > 0,
        "nonneg": lambda: _is_number(v) and v >= 0,
        "number": lambda: _is_number(v),
        "bool": lambda: isinstance(v, bool),
        "filter": lambda: v in FILTERS,
        "imuformat": lambda: v in IMU_FORMATS,
        "gnssformat": lambda: v in GNSS_FORMATS,
        "decimate": lambda: _is_number(v) and float(v).is_integer() and v >= 1,
        "probability": lambda: _is_number(v) and 0 <= v < 1,
        "heading": lambda: v in ("course", "search"),
        "motionsemantics": lambda: v in ("jaxnav", "gnss-ins-sim"),
        "mapping": lambda: isinstance(v, dict),
    }
    return checks[kind]()


def _describe(kind: str, units: str) -> str:
    """What a key must be: units in brackets follow as they are, other notes in parentheses."""
    return f"{_EXPECTED[kind]} {units if units.startswith('[') else f'({units})'}"


def _check_keys(where: str, raw: dict, schema: dict, key_prefix: str) -> None:
    unknown = [k for k in raw if k not in schema]
    if unknown:
        listed = ", ".join(repr(f"{key_prefix}{k}") for k in unknown)
        valid = ", ".join(schema)
        under = f" under '{key_prefix[:-1]}'" if key_prefix else ""
        raise ValueError(f"{where}: unknown key(s) {listed}; valid keys{under}: {valid}")
    for key, (kind, required, units) in schema.items():
        value = raw.get(key)
        if value is None:
            if required:
                raise ValueError(
                    f"{where}: missing required key '{key_prefix}{key}' ({_describe(kind, units)})"
                )
        elif not _valid(kind, value):
            raise ValueError(
                f"{where}: key '{key_prefix}{key}' must be {_describe(kind, units)}; got {value!r}"
            )


def _get(raw: dict, key: str, default: Any) -> Any:
    value = raw.get(key)
    return default if value is None else value


def _check_relations(where: str, raw: dict) -> None:
    if not raw.get("initalign"):
        for key in ("initpos", "initvel", "initatt"):
            if raw.get(key) is None:
                kind, _, units = SCHEMA[key]
                raise ValueError(
                    f"{where}: missing required key '{key}' "
                    f"({_describe(kind, units)}; or set initalign: true)"
                )
    if raw.get("alignheading") == "search" and not raw.get("initalign"):
        raise ValueError(
            f"{where}: key 'alignheading: search' needs initalign: true (the heading "
            "search is part of the alignment from the data)"
        )
    if raw.get("imuformat", "kfgins") != "rtklib-csv":
        for key in ("imutag", "imutimeoffset", "imumount", "imuresample"):
            if raw.get(key) is not None:
                raise ValueError(f"{where}: key '{key}' applies only to imuformat: rtklib-csv")
    if raw.get("gnssformat", "kfgins") != "rtklib-pos":
        for key in ("gnssdecimate", "gnssfloat"):
            if raw.get(key) is not None:
                raise ValueError(f"{where}: key '{key}' applies only to gnssformat: rtklib-pos")
    end, start = _get(raw, "endtime", -1), raw.get("starttime")
    if end != -1 and start is not None and end < start:
        raise ValueError(
            f"{where}: key 'endtime' must be -1 (to the end) or not before starttime ({start!r}); got {end!r}"
        )
    if raw.get("isuseoutage"):
        length, period = _get(raw, "outagelen", 0), _get(raw, "outageperiod", 0)
        if not length > 0:
            raise ValueError(f"{where}: key 'outagelen' must be > 0 when isuseoutage is true; got {length!r}")
        if not period > length:
            raise ValueError(
                f"{where}: key 'outageperiod' must be longer than outagelen "
                f"({length!r} s) when isuseoutage is true; got {period!r}"
            )


def _read_yaml(path: str | os.PathLike[str]) -> dict:
    if os.path.isdir(path):
        raise ValueError(f"{path} is a folder; expected a YAML configuration file")
    with open(path, encoding="utf-8") as stream:
        try:
            raw = yaml.load(stream, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: invalid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: expected a mapping of configuration keys; got {raw!r}")
    return raw


def load_config(path: str | os.PathLike[str]) -> NavConfig:
    """Load and validate a KF-GINS YAML configuration.

    Relative ``imupath``, ``gnsspath`` and ``outputpath`` are taken relative to the folder of
    the configuration file (KF-GINS itself takes them relative to its working directory) and
    returned absolute. Optional keys: ``imudatalen`` (7), ``endtime`` (-1),
    ``initgyrbias``/``initaccbias``/``initgyrscale``/``initaccscale`` (zeros), the
    ``init*std`` of the IMU errors (from ``imunoise``, as KF-GINS), the outage keys (off),
    ``filter`` (ackf) and ``gnssstd`` (none). A key set to null counts as absent.

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: For invalid YAML, an unknown key (listing the valid ones), a missing
            required key, or a value of the wrong type, length or range, naming the file,
            the key and what was expected.
    """
    where = str(path)
    raw = _read_yaml(path)
    _check_keys(where, raw, SCHEMA, "")
    _check_keys(where, raw["imunoise"], NOISE_SCHEMA, "imunoise.")
    _check_relations(where, raw)
    base = Path(os.path.abspath(os.path.dirname(os.fspath(path))))
    values = {k: _convert(SCHEMA[k][0], v, base) for k, v in raw.items() if v is not None}
    noise = raw["imunoise"]
    values["imunoise"] = ImuNoise(**{k: _convert(NOISE_SCHEMA[k][0], v, base) for k, v in noise.items()})
    return NavConfig(**values)


def _convert(kind: str, value: Any, base: Path) -> Any:
    """A validated YAML value as the type of its :class:`NavConfig` field."""
    if kind == "path":  # relative to the configuration file's folder
        return Path(os.path.normpath(base / os.path.expanduser(value)))
    if kind in ("vec3", "std3", "pos3", "pos2"):
        return tuple(float(v) for v in value)
    if kind in ("positive", "nonneg", "number", "probability"):
        return float(value)
    if kind in ("columns", "decimate"):
        return int(value)
    return value


def _fmt(value: Any) -> str:
    """A YAML scalar or flow list that reads back exactly (also with plain PyYAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, int):
        return str(value)
    text = repr(float(value))
    if "e" in text and "." not in text.split("e")[0]:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"  # PyYAML (YAML 1.1) needs the point
    return text


def _path_text(p: Path, base: Path) -> str:
    p = Path(os.path.abspath(p))
    text = p.relative_to(base).as_posix() if p.is_relative_to(base) else str(p)
    return json.dumps(text or ".")  # JSON strings are valid YAML double-quoted strings


#: The raw-data keys' defaults (not written when a config has them: KF-GINS behaviour).
_RAW_DEFAULTS = {
    f.key: f.default
    for f in FIELDS
    if f.group in ("raw", "jaxnav", "align", "aids") and f.key != "filter" and f.default is not None
}


def config_text(cfg: NavConfig, base: Path) -> str:
    """The YAML text of ``cfg``, paths under ``base`` written relative to it."""
    lines = [
        "# KF-GINS configuration (written by jaxnav; schema of i2Nav-WHU/KF-GINS,",
        "# outage keys of i2Nav-WHU/OB_GINS, plus jaxnav's filter and gnssstd)",
    ]
    for key, (_, _, units) in SCHEMA.items():
        value = getattr(cfg, key)
        if key == "imunoise":
            lines.append(f"imunoise:  # {units}")
            for sub, (_, _, sub_units) in NOISE_SCHEMA.items():
                lines.append(f"  {sub}: {_fmt(getattr(value, sub))}  # {sub_units}")
            continue
        if value is None or (key in _RAW_DEFAULTS and value == _RAW_DEFAULTS[key]):
            continue  # jaxnav's keys at their defaults are left out (KF-GINS behaviour)
        if key.endswith("path") or key == "imutag":
            text = _path_text(value, base)
        elif key == "imudatarate" and float(value).is_integer():
            text = str(int(value))  # KF-GINS reads it with as<int>()
        else:
            text = _fmt(value)
        lines.append(f"{key}: {text}  # {units}")
    return "\n".join(lines) + "\n"


def write_config(path: str | os.PathLike[str], cfg: NavConfig) -> Path:
    """Write ``cfg`` as a KF-GINS YAML configuration, atomically.

    Every key is written (the IMU-error std filled in), so the file also runs with KF-GINS;
    paths inside the file's folder are written relative to it, others absolute (relative
    paths in ``cfg`` are taken relative to the working directory). ``load_config`` of the
    result equals ``cfg`` when ``cfg``'s paths are absolute and normalized.
    """
    base = Path(os.path.abspath(os.path.dirname(os.fspath(path))))
    return atomic_write(path, config_text(cfg, base))
