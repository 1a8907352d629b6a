"""Finding, reading and checking the YAML files in ``config/`` (no ROS)."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Collection, Mapping

import numpy as np
import yaml

PACKAGE_NAME = "vortex_autonomy"


class ConfigError(ValueError):
    """A configuration file or value is malformed or inconsistent; the message names the field."""


def config_dir() -> Path:
    """The directory holding the package's configuration files.

    Order: ``$VORTEX_CONFIG_DIR``; ``config/`` beside the Python packages (a source checkout or an
    editable install); ``share/vortex_autonomy/config`` of a colcon/ament install prefix.
    """
    env = os.environ.get("VORTEX_CONFIG_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "config" / "vehicle.yaml").is_file() and (parent / "package.xml").is_file():
            return parent / "config"
        share = parent / "share" / PACKAGE_NAME / "config"
        if (share / "vehicle.yaml").is_file():
            return share
    raise ConfigError(
        "cannot find the configuration directory (config/vehicle.yaml); set VORTEX_CONFIG_DIR"
    )


def config_path(name: str | os.PathLike[str]) -> Path:
    """``name`` as given if it is an existing path, else the file of that name in :func:`config_dir`."""
    p = Path(name)
    if p.is_file():
        return p
    candidate = config_dir() / p
    if candidate.is_file():
        return candidate
    raise ConfigError(f"{name}: no such file (looked in . and {config_dir()})")


#: Largest configuration file read [bytes]: a scenario of 10,000 waypoints is about 300 KB.
#: The largest position a file or a message may give, in odom [m] (contract.MAX_POSITION_M):
#: a finite waypoint beyond it is refused where it enters (a scenario, a waypoint message).
MAX_POSITION_M = 1e5

MAX_YAML_BYTES = 16 * 1024 * 1024
#: Deepest nesting of mappings and sequences accepted (ours nest 4 deep).
MAX_YAML_DEPTH = 32
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml when available


def _check_yaml_events(text: str, p: Path) -> None:
    """Refuse aliases (``*name``: a few lines of them expand to gigabytes, the "billion laughs")
    and nesting deeper than :data:`MAX_YAML_DEPTH` (PyYAML recurses once per level), from the
    parser's event stream, before anything is built."""
    depth = 0
    for event in yaml.parse(text, Loader=_YAML_LOADER):
        if isinstance(event, yaml.AliasEvent):
            mark = event.start_mark
            raise ConfigError(f"{p}: line {mark.line + 1}: YAML aliases (*{event.anchor}) are "
                              "not allowed in configuration files")
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_YAML_DEPTH:
                raise ConfigError(f"{p}: line {event.start_mark.line + 1}: nested deeper than "
                                  f"{MAX_YAML_DEPTH} levels")
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1


def load_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a YAML mapping. A missing, unreadable, binary, oversized (> 16 MiB) or malformed file,
    aliases, nesting deeper than 32 levels, or a non-mapping is a :class:`ConfigError` whose
    message begins with the file."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(f"{p}: larger than {MAX_YAML_BYTES // (1024 * 1024)} MiB; not a "
                          "configuration file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a UTF-8 text file (byte {exc.start} is "
                          f"0x{raw[exc.start]:02x})") from None
    if "\0" in text:
        raise ConfigError(f"{p}: not a text file (contains NUL bytes)")
    try:
        _check_yaml_events(text, p)
        data = yaml.load(text, Loader=_YAML_LOADER)  # noqa: S506 - a safe loader, checked above
    except yaml.YAMLError as exc:
        detail = " ".join(str(exc).split())
        raise ConfigError(f"{p}: not valid YAML ({detail})") from None
    except (RecursionError, MemoryError):
        raise ConfigError(f"{p}: too deeply nested or too large to read") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping at the top level")
    return data


def section_applies(key: str, fqn: str) -> bool:
    """Whether a params-file section ``key`` applies to the node ``fqn`` (``/ns/name``), as rcl
    matches it: a key without a leading ``/`` is absolute (``guidance`` is ``/guidance``, the
    root namespace only); ``*`` is one token, ``**`` any number (``/**`` every node,
    ``/**/guidance`` the guidance under any namespace)."""
    want = [t for t in fqn.split("/") if t]
    pat = [t for t in str(key).split("/") if t]

    def match(i: int, j: int) -> bool:
        if i == len(pat):
            return j == len(want)
        if pat[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(want) + 1))
        if j == len(want):
            return False
        return (pat[i] == "*" or pat[i] == want[j]) and match(i + 1, j + 1)
    return match(0, 0)


def ros_parameters(data: Mapping[str, Any], node: str, source: str = "",
                   declared: Collection[str] | None = None,
                   namespace: str = "/") -> dict[str, Any]:
    """The ``ros__parameters`` of ``node`` (in ``namespace``) from a ROS 2 params-file mapping:
    every section that applies to it (:func:`section_applies`: ``/**``, ``/**/node``, ``node``,
    ...), later sections over earlier ones, as rclpy applies them (file order, not
    specificity; our files put ``/**`` first).

    With ``declared`` (the names the node declares) a value of a section for several nodes (a
    key with a wildcard) that the node does not declare is left out, as rclpy leaves it unused;
    a section for the node alone is kept whole.
    """
    fqn = f"{namespace.rstrip('/')}/{node}"
    out: dict[str, Any] = {}
    for key, section in data.items():
        if not section_applies(key, fqn):
            continue
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ConfigError(f"{source}: {key}: expected a 'ros__parameters' mapping")
        values = section["ros__parameters"]
        if "*" in str(key) and str(key).strip("/").split("/")[-1] in ("*", "**") \
                and declared is not None:
            values = {k: v for k, v in values.items() if k in declared}
        out.update(values)
    return out


def as_matrix(value: Any, shape: tuple[int, ...], field: str) -> np.ndarray:
    """``value`` as a finite, read-only float array of ``shape``; else a ConfigError naming ``field``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: not a numeric array") from None
    if arr.shape != shape:
        raise ConfigError(f"{field}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{field}: contains NaN or infinity")
    arr.setflags(write=False)
    return arr


def as_float(value: Any, field: str, *, low: float | None = None, high: float | None = None,
             low_open: bool = False) -> float:
    """``value`` as a finite float within [low, high] (``(low, high]`` if ``low_open``)."""
    if isinstance(value, bool):
        raise ConfigError(f"{field}: expected a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ConfigError(f"{field}: must be finite, got {value!r}")
    if low is not None and (x < low or (low_open and x == low)):
        raise ConfigError(f"{field}: must be {'>' if low_open else '>='} {low}, got {x}")
    if high is not None and x > high:
        raise ConfigError(f"{field}: must be <= {high}, got {x}")
    return x


def require(data: Mapping[str, Any], key: str, source: str) -> Any:
    """``data[key]``, or a ConfigError saying the field is missing."""
    if key not in data:
        raise ConfigError(f"{source}: missing field '{key}'")
    return data[key]
