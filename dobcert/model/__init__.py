"""The model layer: validated, immutable descriptions of a DOB loop of the paper's class.

Nothing here knows about realizations, solvers or the CLI. :mod:`dobcert.model.loop`
holds the loop's blocks, :mod:`dobcert.model.plant` the uncertain plant box,
:mod:`dobcert.model.config` the TOML schema, :mod:`dobcert.core.validate` the shared
validators, and :mod:`dobcert.model.examples` the built-in examples.
"""

from dobcert.model.loop import Controller, DOBLoop, NominalModel, QFilter, Unmodeled
from dobcert.model.plant import PlantBox, PlantPoint, UncertainParameter

__all__ = ["Controller", "DOBLoop", "NominalModel", "QFilter", "Unmodeled", "PlantBox", "PlantPoint",
           "UncertainParameter"]
