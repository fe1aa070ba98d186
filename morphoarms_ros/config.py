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


def nested_params(flat: dict[str, Any]) -> dict[str, Any]:
    """The inverse of the flattening load_node_params does: "balance.sway" -> balance: {sway}."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = out
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def safe_load_yaml(text: str) -> Any:
    """``yaml.safe_load`` with libyaml's parser when PyYAML was built with it (the same
    documents, several times faster: reading config/ was a third of a replay's start-up).
    A document libyaml refuses is read again by PyYAML's own parser, whose error names
    the character or alias at fault."""
    fast = getattr(yaml, "CSafeLoader", None)
    if fast is not None:
        try:
            return yaml.load(text, Loader=fast)
        except yaml.YAMLError:
            pass
    return yaml.safe_load(text)


def load_yaml(name: str | os.PathLike) -> tuple[Path, Any]:
    """Read a YAML file (a bare name is looked up in the config folder): (path, document).
    A missing or malformed file raises ConfigError naming it."""
    from morphoarms_ros.inputs import InputFileError, read_input_text

    path = config_path(str(name))
    try:
        # a regular file only: a FIFO or /dev/zero named as a params file would hang
        return path, (safe_load_yaml(read_input_text(path, "the file")) or {})
    except InputFileError as exc:
        if not os.path.lexists(path):
            raise ConfigError(f"cannot read {path}: no such file") from None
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


def known_parameters() -> dict[str, frozenset[str]]:
    """Every node's parameters, flattened, as the files in config/ give them (a test keeps
    each file equal to its node's declared parameters); "/**" holds the shared ones."""
    known: dict[str, set[str]] = {}
    for file in sorted(config_dir().glob("*.yaml")):
        try:
            _, document = load_yaml(file)
        except ConfigError:
            continue
        if not isinstance(document, dict):
            continue
        for section, body in document.items():
            if not (isinstance(body, dict) and isinstance(body.get("ros__parameters"), dict)):
                continue
            flat: dict[str, Any] = {}
            _flatten("", body["ros__parameters"], flat)
            known.setdefault(str(section).lstrip("/") or "/**", set()).update(flat)
    if "**" in known:
        known["/**"] = known.pop("**")
    return {node: frozenset(names) for node, names in known.items()}


#: Parameters every rclpy node has besides its own.
RCLPY_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


def params_file_problems(path: str | os.PathLike, option: str = "--params") -> list[str]:
    """Typos in a ROS params file, one sentence each: a section naming no node of the suite
    (a misspelt node name) and a parameter its node does not have, each with the nearest
    name when there is one. ConfigError if the file cannot be read at all."""
    import difflib

    file, document = load_yaml(path)
    if not isinstance(document, dict):
        raise ConfigError(f"{file}: expected a mapping of node names")
    known = known_parameters()
    shared = known.get("/**", frozenset())
    every = frozenset().union(*known.values()) if known else frozenset()
    nodes = sorted(n for n in known if n != "/**")
    problems = []
    for section, body in document.items():
        name = str(section)
        node = "/**" if name in ("/**", "**") else name.lstrip("/")
        if node != "/**" and node not in known:
            near = difflib.get_close_matches(node, nodes, n=1)
            hint = f"; did you mean {near[0]}?" if near else f" (the nodes: {', '.join(nodes)})"
            problems.append(f"{option} {file}: {name!r} is no node of the suite{hint}")
            continue
        if not (isinstance(body, dict) and isinstance(body.get("ros__parameters", {}), dict)):
            problems.append(f"{option} {file}: section {name!r} needs a ros__parameters mapping")
            continue
        flat: dict[str, Any] = {}
        _flatten("", body.get("ros__parameters") or {}, flat)
        allowed = (every if node == "/**" else known[node] | shared) | RCLPY_PARAMETERS
        for parameter in flat:
            if parameter in allowed:
                continue
            near = difflib.get_close_matches(parameter, sorted(allowed), n=1)
            hint = f"; did you mean {near[0]}?" if near else ""
            owner = "no node" if node == "/**" else node
            problems.append(f"{option} {file}: {owner} has no parameter {parameter!r}{hint}")
    return problems
