"""ROS 2 parameter files (``node: ros__parameters: {...}``) read without ROS: the graph's
``--params`` file and the plant file ``wire-sim identify`` writes.

A section is named by a node's name, with or without its namespace's slash (``wire_plant``,
``/wire_plant``, ``/**/wire_plant``), or ``/**`` for every node, as rcl reads the file; a
wildcard's parameter goes to each node that declares it (``DECLARED``), and one that no node
declares is refused like a typo in a node's own section.
"""

from dataclasses import fields, is_dataclass
import os
from pathlib import Path

from wire_core.dsp import DspConfig
from wire_core.faults import PlantFaults
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.validation import ConfigError, read_yaml
from wire_graph.contract import NODE_NAMES
ROLES = {name: role for role, name in NODE_NAMES.items()}
PATH_PARAMETERS = {"controller": ("controllers_dir",)}   # relative to the parameter file's folder
WILDCARD = "/**"


def config_names(defaults, prefix: str = "") -> list[str]:
    """The parameter names ``wire_graph.parameters.declare_config`` declares for a dataclass."""
    names = []
    for spec in fields(defaults):
        if not spec.metadata.get("parameter", True):
            continue
        value = getattr(defaults, spec.name)
        names += config_names(value, f"{prefix}{spec.name}.") if is_dataclass(value) else [prefix + spec.name]
    return names


# What each node declares (tests/test_design_plant.py checks the lists against live nodes); the last
# two names of COMMON every rclpy node declares.
COMMON = ("lockstep_observers", "use_sim_time", "start_type_description_service")
PLANT_NODE_PARAMETERS = ("tick", "duration", "real_time_factor", "peer_timeout", *COMMON)
DECLARED = {
    "plant": {*config_names(PlantParameters.identified()), *config_names(PlantFaults(), "faults."),
              *PLANT_NODE_PARAMETERS},
    "bridge": {*config_names(DspConfig()), "tick", "watchdog_timeout", *COMMON},
    "controller": {"law", "controllers_dir", "reload", "switch_schedule", "bumpless_time_constant", "sil",
                   "sil_precision", "sil_realization", *config_names(Reference(), "reference."), *COMMON},
}


def section_role(path: Path, node: str) -> str | None:
    """The role a section of a parameter file is for (None: every node, ``/**``)."""
    if node == WILDCARD:
        return None
    name = node.removeprefix("/**/").removeprefix("/") if isinstance(node, str) else node
    if name not in ROLES:
        raise ConfigError(f"{path}: {node}: unknown node (expected {', '.join(sorted(ROLES))}, or {WILDCARD} for "
                          "every node)")
    return ROLES[name]


def read_parameter_file(path: Path) -> dict:
    """{role: {name: value}} from a ROS parameters file; one-line errors name the file. A relative
    path in it (PATH_PARAMETERS) is relative to the file's folder, and made absolute here. A node's
    own section wins over ``/**``, whichever comes first."""
    path = Path(path)
    document = read_yaml(path)
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: expected node names at the top level")
    own, shared = {}, {}
    for node, body in document.items():
        role = section_role(path, node)
        if not isinstance(body, dict) or set(body) != {"ros__parameters"} or not isinstance(
                body["ros__parameters"], dict):
            raise ConfigError(f"{path}: {node}: expected one key ros__parameters with a mapping")
        try:
            values = flatten(body["ros__parameters"])
        except ConfigError as error:
            raise ConfigError(f"{path}: {node}: {error}") from None
        if role is None:
            shared.update(values)
        else:
            own.setdefault(role, {}).update(values)
    for name in shared:
        if not any(name in DECLARED[role] for role in DECLARED):
            raise ConfigError(f"{path}: {WILDCARD}: {name}: unknown parameter (no node declares it)")
    parameters = {}
    for role in DECLARED:
        values = {name: value for name, value in shared.items() if name in DECLARED[role]}
        values.update(own.get(role, {}))
        if role in own or values:
            parameters[role] = values
    for role, values in parameters.items():
        for name in PATH_PARAMETERS.get(role, ()):
            if isinstance(values.get(name), str):
                values[name] = os.path.abspath(path.parent / values[name])
    return parameters


def flatten(mapping: dict, prefix: str = "") -> dict:
    """ROS nested parameter names: {a: {b: 1}} -> {'a.b': 1}."""
    flat = {}
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ConfigError(f"{prefix}{key!r}: a parameter name must be text")
        if isinstance(value, dict):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


def plant_file(path: Path) -> PlantParameters:
    """The plant a parameter file gives wire_plant: its 2-mass fields over the node's defaults
    (eq. (2), Table 1), as ``wire-sim run --params`` runs it; refused in one line naming the file,
    a key wire_plant does not declare included (as the node refuses it)."""
    path = Path(path)
    values = read_parameter_file(path).get("plant")
    if values is None:
        raise ConfigError(f"{path}: no {NODE_NAMES['plant']}: ros__parameters: section (a plant file, "
                          "as wire-sim identify writes)")
    unknown = sorted(key for key in values if key not in DECLARED["plant"])
    if unknown:
        raise ConfigError(f"{path}: {NODE_NAMES['plant']}: {unknown[0]}: unknown parameter")
    try:
        return PlantParameters.with_fields(values)
    except ConfigError as error:
        raise ConfigError(f"{path}: {NODE_NAMES['plant']}: {error}") from None
