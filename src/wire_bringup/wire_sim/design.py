"""The H-infinity mixed-sensitivity design of section 4 on any plant."""

from dataclasses import dataclass
import hashlib
from pathlib import Path

from wire_core.laws import ControlLaw, build_law
from wire_core.plant import PlantParameters
from wire_core.validation import ConfigError, instance, read_text

from .models import PATH, as_plant


@dataclass
class HinfDesign:
    """A section-4 H-infinity design (``wire_core.hinf.design``).

    Attributes
    ----------
    result : wire_core.hinf.DesignResult
        gamma, the full-order and reduced controllers, the discrete one, the loop analysis.
    document : dict
        The lti coefficient file, with its provenance.
    source : str
        What was designed on: the design file, and the plant's file when one was given.
    """

    result: object
    document: dict
    source: str

    @property
    def header(self) -> str:
        """The coefficient file's comment header."""
        from wire_core.hinf_files import HEADER
        return HEADER.format(source=self.source)

    @property
    def gamma(self) -> float:
        """The achieved H-infinity norm; below 1 the specification (4) holds."""
        return self.result.gamma

    def law(self) -> ControlLaw:
        """The designed controller as a law (lti), ready for ``simulate``."""
        return build_law(self.document)

    def write(self, path, overwrite: bool = False) -> Path:
        """Write the coefficient file (deterministic YAML, atomically) and return its path; a file
        that exists is refused (ConfigError) unless ``overwrite`` (wire_core.outputs)."""
        from wire_core.hinf_files import dump_yaml
        from wire_core.outputs import write_file
        return write_file(path, dump_yaml(self.document, self.header), overwrite)


def design_hinf(plant=None, weights=None, **changes) -> HinfDesign:
    """Run the H-infinity mixed-sensitivity design of section 4 (eqs. 4-21).

    Parameters
    ----------
    plant : str, Path or PlantParameters, optional
        The plant designed on: a plant parameter file (its provenance records the file and its
        sha256) or parameters; default the design file's eq. (2).
    weights : str or Path, optional
        Design inputs (default the project's ``config/design/hinf.yaml``).
    **changes
        Fields of ``wire_core.hinf.DesignInputs`` to change, e.g. ``rho=3000.0``,
        ``control_weight=1e-3``.

    Returns
    -------
    HinfDesign
    """
    from wire_core import hinf
    from wire_core.hinf_files import controller_document
    from wire_graph.parameters import config_dir
    if weights is not None:
        instance("weights", weights, PATH, "a design file's path")
    weights = Path(weights) if weights is not None else config_dir() / "design" / "hinf.yaml"
    hinf.load_design(weights, **changes)     # every change checked as the file's values are
    source, plant_source = label(weights), None
    if plant is not None:
        parameters = as_plant(plant)
        plant_source = {"parameters": {name: float(value) for name, value in vars(parameters).items()}}
        where = "the given 2-mass parameters"
        if not isinstance(plant, PlantParameters):
            where = label(Path(plant))
            plant_source = {"file": where, "sha256": hashlib.sha256(read_text(plant).encode()).hexdigest(),
                            **plant_source}
        numerator, denominator = parameters.transfer_function()
        changes = {"plant_numerator": tuple(float(c) for c in numerator),
                   "plant_denominator": tuple(float(c) for c in denominator), "output_gain": parameters.k_t,
                   **changes}
        source = f"{source} on the plant of {where}"
    try:
        result = hinf.design(hinf.load_design(weights, **changes))
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    return HinfDesign(result, controller_document(result, label(weights), plant_source), source)


def label(path: Path) -> str:
    """A path as provenance records it: relative to the repository root inside it, else absolute."""
    from wire_graph.parameters import config_dir
    try:
        return path.resolve().relative_to(config_dir().parent).as_posix()
    except ValueError:
        return str(path.resolve())


