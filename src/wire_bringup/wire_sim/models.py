"""The pieces of a run: the plant, a law, its coefficient file, the reference."""

from dataclasses import fields
from pathlib import Path

from wire_core.laws import ControlLaw, build_law, load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.validation import ConfigError, filesystem_path, instance

PATH = (str, Path)


def plant(file=None, **changes) -> PlantParameters:
    """The 2-mass plant (paper eqs. 1-2, Table 1, section 2.2's friction and backlash).

    Parameters
    ----------
    file : str or Path, optional
        A ROS parameter file with a ``wire_plant: ros__parameters:`` section (as ``wire-sim
        identify`` writes); its 2-mass fields replace the defaults, as ``wire-sim run --params``
        runs it.
    **changes
        Fields of ``wire_core.plant.PlantParameters`` to change, e.g. ``wire_stiffness=4200.0``
        (N/m), ``coulomb_friction=3.0`` (N), ``backlash=0.5e-3`` (m).

    Returns
    -------
    PlantParameters
        Validated against ``wire_core.plant.RANGES``; the default is eq. (2) inverted.

    Raises
    ------
    ConfigError
        One line naming the file or the field and the reason.
    """
    from wire_bringup.parameter_files import plant_file
    unknown = sorted(set(changes) - {f.name for f in fields(PlantParameters)})
    if unknown:
        raise ConfigError(f"{unknown[0]}: not a plant parameter (expected one of "
                          f"{', '.join(f.name for f in fields(PlantParameters))})")
    base = plant_file(filesystem_path("file", file)) if file is not None else PlantParameters.identified()
    return base.replace(**changes)


def as_plant(value, name: str = "plant") -> PlantParameters:
    """A PlantParameters, a plant parameter file's path (``plant(file)``) or None (the default)."""
    if value is None:
        return PlantParameters.identified()
    if isinstance(value, PATH):
        return plant(value)
    return instance(name, value, PlantParameters, "PlantParameters (wire_sim.plant()), a plant file's path or None")


def law(source, controllers_dir=None) -> ControlLaw:
    """A configured control law (ros2_control's *configure*: every coefficient validated).

    Parameters
    ----------
    source : str, Path or dict
        A law's name (``"pd"``, ``"observer"``, ``"smc"``, ``"hinf"``, ``"hinf_paper"``,
        ``"identify"``: the coefficient file ``NAME.yaml`` of ``controllers_dir``), the path of a
        coefficient file, or a coefficient document as a mapping (``law``, ``sample_period``,
        ``coefficients``).
    controllers_dir : str or Path, optional
        Folder of coefficient files (default: the project's ``config/controllers``).

    Returns
    -------
    ControlLaw
        Its ``form`` (``LawForm``) is the discrete system the compiled loop runs.
    """
    instance("source", source, (*PATH, dict), "a law's name, a coefficient file's path or a coefficient document")
    if isinstance(source, dict):
        return build_law(source)
    path = Path(source)
    return load_law_file(path if path.suffix in (".yaml", ".yml") else coefficient_file(source, controllers_dir))


def as_law(value, name: str = "control_law") -> ControlLaw:
    """A ControlLaw, or what ``law()`` takes (a name, a file, a document)."""
    return value if isinstance(value, ControlLaw) else law(value) if isinstance(value, (*PATH, dict)) else instance(
        name, value, ControlLaw, "a ControlLaw (wire_sim.law()) or a law's name")


def coefficient_file(name: str, controllers_dir=None, argument: str = "law") -> Path:
    """The coefficient file ``NAME.yaml`` of ``controllers_dir`` (default the project's
    ``config/controllers``); ConfigError "ARGUMENT: no coefficient file PATH for law 'NAME'"."""
    from wire_graph.parameters import config_dir
    instance(argument, name, str, "a law's name")
    filesystem_path(argument, name)
    folder = filesystem_path("controllers_dir", controllers_dir) if controllers_dir is not None else None
    path = (folder or config_dir() / "controllers") / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"{argument}: no coefficient file {path} for law {name!r}")
    return path


def reference(shape: str = "square", frequency: float = 0.5, amplitude: float = 0.5,
              offset: float = 0.5) -> Reference:
    """The reference r(t) (rad): the paper's experiments are ``square`` and ``sine`` at 0.5 Hz,
    1 rad wide (offset 0.5, amplitude 0.5); also ``step`` and ``triangle``.

    Returns
    -------
    Reference
        Validated: offset +- amplitude within the load sensor's range, frequency below Nyquist.
    """
    return Reference(shape, frequency, amplitude, offset)


def as_reference(value, name: str = "reference") -> Reference:
    """A Reference, a shape's name (the paper's 0.5 Hz, 1 rad wave of that shape) or None (its square)."""
    if value is None:
        return Reference("square")
    if isinstance(value, str):
        return Reference(value)
    return instance(name, value, Reference, "a Reference (wire_sim.reference()), a shape's name or None")
