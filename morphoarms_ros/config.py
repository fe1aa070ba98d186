"""Where the YAML configuration lives and how to read it without ROS.

Config files are ROS parameter files (``node_name: ros__parameters: ...``, with ``/**``
for values every node shares), so the nodes load them with ``--params-file`` and the
pure cores (replay, CLI) read the very same values through :func:`load_node_params`.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

ENV_CONFIG_DIR = "MORPHOARMS_CONFIG_DIR"


class ConfigError(ValueError):
    """A configuration file is missing or malformed."""


def config_dir() -> Path:
    """The config folder: $MORPHOARMS_CONFIG_DIR, the repository's ``config/``, or the
    ``share/morphoarms_ros/config`` of a colcon install."""
    env = os.environ.get(ENV_CONFIG_DIR)
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parent.parent / "config"
    if repo.is_dir():
        return repo
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("morphoarms_ros")) / "config"
    except Exception as exc:  # not on an ament install either
        raise ConfigError(f"cannot find the config folder (set {ENV_CONFIG_DIR}): {exc}") from exc


def config_path(name: str) -> Path:
    path = Path(name)
    return path if path.is_absolute() or path.exists() else config_dir() / name


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for key, sub in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), sub, out)
    else:
        out[prefix] = value


def load_yaml(name: str | os.PathLike) -> tuple[Path, Any]:
    """Read a YAML file (a bare name is looked up in the config folder): (path, document).
    A missing or malformed file raises ConfigError naming it."""
    from morphoarms_ros.inputs import InputFileError, read_input_text

    path = config_path(str(name))
    try:
        # a regular file only: a FIFO or /dev/zero named as a params file would hang
        return path, (yaml.safe_load(read_input_text(path, "the params file")) or {})
    except InputFileError as exc:
        raise ConfigError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path} is not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
        raise ConfigError(f"{path} is not valid YAML{where}: {problem}") from exc


def load_node_params(file_name: str | os.PathLike, node_name: str) -> dict[str, Any]:
    """Parameters that ``node_name`` gets from a ROS parameter file, flattened with dots.

    ``/**`` values come first and the node's own section overrides them, as in rcl.
    """
    path, document = load_yaml(file_name)
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: expected a mapping of node names")
    params: dict[str, Any] = {}
    for section in ("/**", node_name, "/" + node_name):
        body = document.get(section)
        if body is None:
            continue
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters", {}), dict):
            raise ConfigError(f"{path}: section {section!r} needs a ros__parameters mapping")
        _flatten("", body.get("ros__parameters", {}), params)
    return params
