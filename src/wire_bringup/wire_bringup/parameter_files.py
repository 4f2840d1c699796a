"""ROS 2 parameter files (``node: ros__parameters: {...}``) read without ROS: the graph's
``--params`` file and the plant file ``wire-sim identify`` writes.
"""

from dataclasses import fields
import os
from pathlib import Path

from wire_core.plant import PlantParameters
from wire_core.validation import ConfigError, read_yaml
from wire_graph.contract import NODE_NAMES
ROLES = {name: role for role, name in NODE_NAMES.items()}
PATH_PARAMETERS = {"controller": ("controllers_dir",)}   # relative to the parameter file's folder


def read_parameter_file(path: Path) -> dict:
    """{role: {name: value}} from a ROS parameters file; one-line errors name the file. A relative
    path in it (PATH_PARAMETERS) is relative to the file's folder, and made absolute here."""
    path = Path(path)
    document = read_yaml(path)
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: expected node names at the top level")
    parameters = {}
    for node, body in document.items():
        if node not in ROLES:
            raise ConfigError(f"{path}: {node}: unknown node (expected {', '.join(sorted(ROLES))})")
        if not isinstance(body, dict) or set(body) != {"ros__parameters"} or not isinstance(
                body["ros__parameters"], dict):
            raise ConfigError(f"{path}: {node}: expected one key ros__parameters with a mapping")
        values = parameters[ROLES[node]] = flatten(body["ros__parameters"])
        for name in PATH_PARAMETERS.get(ROLES[node], ()):
            if isinstance(values.get(name), str):
                values[name] = os.path.abspath(path.parent / values[name])
    return parameters


def flatten(mapping: dict, prefix: str = "") -> dict:
    """ROS nested parameter names: {a: {b: 1}} -> {'a.b': 1}."""
    flat = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


# wire_plant's parameters besides the plant's fields (tests/test_design_plant.py checks them against
# the node's declarations)
PLANT_NODE_PARAMETERS = ("tick", "duration", "real_time_factor", "peer_timeout", "lockstep_observers",
                         "use_sim_time", "start_type_description_service")   # the last two: every rclpy node


def plant_file(path: Path) -> PlantParameters:
    """The plant a parameter file gives wire_plant: its 2-mass fields over the node's defaults
    (eq. (2), Table 1), as ``wire-sim run --params`` runs it; refused in one line naming the file,
    a key wire_plant does not declare included (as the node refuses it)."""
    path = Path(path)
    values = read_parameter_file(path).get("plant")
    if values is None:
        raise ConfigError(f"{path}: no {NODE_NAMES['plant']}: ros__parameters: section (a plant file, "
                          "as wire-sim identify writes)")
    known = {f.name for f in fields(PlantParameters)} | set(PLANT_NODE_PARAMETERS)
    unknown = sorted(key for key in values if key not in known and not key.startswith("faults."))
    if unknown:
        raise ConfigError(f"{path}: {NODE_NAMES['plant']}: {unknown[0]}: unknown parameter")
    try:
        return PlantParameters.with_fields(values)
    except ConfigError as error:
        raise ConfigError(f"{path}: {NODE_NAMES['plant']}: {error}") from None
