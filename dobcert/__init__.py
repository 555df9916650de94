"""dobcert: certified robust stability of disturbance-observer loops under unmodeled dynamics.

Implements Joo, "Performance Recovery and Stability Analysis of Disturbance Observer
Under Unmodeled Dynamics", Sensors 24(23), 7850, 2024; ``docs/theory.md`` restates the
equations the package uses (with the corrected γ9).

Public API (each name is imported lazily from the module of its pipeline stage):

* model and assembly: :func:`load`, :mod:`examples`, :func:`closed_loop`, :func:`descriptor`,
  :func:`reduced`;
* references: :func:`af_symbolic` (Lemma 1; :func:`af_exact` is its older name),
  :func:`sampled_stability`, :func:`analytic_bounds`
  (Theorem 2);
* certificates: :func:`certify`, :func:`verify`, :class:`Certificate`;
* the main job: :func:`bisect`; many of them, on local processes or a Dask cluster:
  :func:`stability_map` (over τ̄_v) and :func:`sweep` (over loops); performance:
  :func:`simulate`;
* python-control: :func:`from_control` (with :class:`UncertainTF`, interval transfer
  functions), :func:`to_control`; the robust stability margin: :func:`stability_margin`.
* certified performance recovery (``docs/recovery.md``): :func:`recovery_gains`,
  :func:`recovery_sweep`, :func:`certify_recovery`, :func:`verify_recovery`.

Examples
--------
>>> import dobcert
>>> loop = dobcert.examples.paper()
>>> dobcert.closed_loop(loop, tau_q=0.1, tau_v=0.02).shape
(8, 8)
"""

from __future__ import annotations

import importlib
import sys
from typing import TYPE_CHECKING, Any, cast

from dobcert.core.exceptions import ConfigError, DobcertError, ModelError, SolverFailure, VerificationError

if TYPE_CHECKING:  # the lazy names below, for type checkers (at run time each is imported on first use;
    # "X as X" marks a re-export)
    from dobcert.batch.maps import MapResult as MapResult
    from dobcert.batch.maps import stability_map as stability_map
    from dobcert.batch.sweeps import SweepResult as SweepResult
    from dobcert.batch.sweeps import sweep as sweep
    from dobcert.certificates.certificate import Certificate as Certificate
    from dobcert.certificates.certifier import Certifier as Certifier
    from dobcert.certificates.certifier import CertifyOptions as CertifyOptions
    from dobcert.certificates.certifier import certify as certify
    from dobcert.certificates.recovery_certificate import RecoveryCertificate as RecoveryCertificate
    from dobcert.certificates.recovery_certificate import certify_recovery as certify_recovery
    from dobcert.certificates.recovery_certificate import verify_recovery as verify_recovery
    from dobcert.certificates.verify import verify as verify
    from dobcert.lmi.af import AfCertificate as AfCertificate
    from dobcert.lmi.af import certify_af as certify_af
    from dobcert.lmi.check import VerificationReport as VerificationReport
    from dobcert.model import examples as examples
    from dobcert.model.affine import AffinePlantBox as AffinePlantBox
    from dobcert.model.config import load as load
    from dobcert.model.loop import Controller as Controller
    from dobcert.model.loop import DOBLoop as DOBLoop
    from dobcert.model.loop import NominalModel as NominalModel
    from dobcert.model.loop import PlantBox as PlantBox
    from dobcert.model.loop import PlantPoint as PlantPoint
    from dobcert.model.loop import QFilter as QFilter
    from dobcert.model.loop import Unmodeled as Unmodeled
    from dobcert.model.transfer import UncertainTF as UncertainTF
    from dobcert.references.lemma1 import AfExact as AfExact
    from dobcert.references.lemma1 import AfSymbolic as AfSymbolic
    from dobcert.references.lemma1 import af_exact as af_exact
    from dobcert.references.lemma1 import af_symbolic as af_symbolic
    from dobcert.references.sampled import SampledStability as SampledStability
    from dobcert.references.sampled import sampled_stability as sampled_stability
    from dobcert.references.theorem2 import AnalyticBounds as AnalyticBounds
    from dobcert.references.theorem2 import analytic_bounds as analytic_bounds
    from dobcert.search.intervals import BisectionResult as BisectionResult
    from dobcert.search.intervals import bisect as bisect
    from dobcert.search.margin import MarginResult as MarginResult
    from dobcert.search.margin import stability_margin as stability_margin
    from dobcert.search.recovery import RecoveryResult as RecoveryResult
    from dobcert.search.recovery import RecoverySweep as RecoverySweep
    from dobcert.search.recovery import recovery_gains as recovery_gains
    from dobcert.search.recovery import recovery_sweep as recovery_sweep
    from dobcert.search.tau_v import TauVResult as TauVResult
    from dobcert.search.tau_v import bisect_tau_v as bisect_tau_v
    from dobcert.systems.control import from_control as from_control
    from dobcert.systems.control import to_control as to_control
    from dobcert.systems.descriptor import descriptor as descriptor
    from dobcert.systems.realizations import closed_loop as closed_loop
    from dobcert.systems.realizations import closed_loop_system as closed_loop_system
    from dobcert.systems.realizations import reduced as reduced
    from dobcert.systems.simulation import SimulationResult as SimulationResult
    from dobcert.systems.simulation import simulate as simulate

# name -> module of the pipeline stage that defines it. Nothing heavy is imported by
# ``import dobcert`` (not even numpy), so the command line starts fast
# (benchmarks/startup.py, tests/cli/test_startup.py).
_LAZY = {
    "load": "dobcert.model.config",
    "DOBLoop": "dobcert.model.loop", "PlantBox": "dobcert.model.loop", "PlantPoint": "dobcert.model.loop",
    "NominalModel": "dobcert.model.loop", "Controller": "dobcert.model.loop", "QFilter": "dobcert.model.loop",
    "Unmodeled": "dobcert.model.loop",
    "closed_loop": "dobcert.systems.realizations", "closed_loop_system": "dobcert.systems.realizations",
    "descriptor": "dobcert.systems.descriptor", "reduced": "dobcert.systems.realizations",
    "af_symbolic": "dobcert.references.lemma1", "AfSymbolic": "dobcert.references.lemma1",
    "af_exact": "dobcert.references.lemma1", "AfExact": "dobcert.references.lemma1",  # older names of the two above
    "sampled_stability": "dobcert.references.sampled", "SampledStability": "dobcert.references.sampled",
    "analytic_bounds": "dobcert.references.theorem2", "AnalyticBounds": "dobcert.references.theorem2",
    "certify": "dobcert.certificates.certifier", "verify": "dobcert.certificates.verify",
    "Certificate": "dobcert.certificates.certificate", "Certifier": "dobcert.certificates.certifier",
    "CertifyOptions": "dobcert.certificates.certifier", "VerificationReport": "dobcert.lmi.check",
    "certify_af": "dobcert.lmi.af", "AfCertificate": "dobcert.lmi.af",
    "bisect": "dobcert.search.intervals", "BisectionResult": "dobcert.search.intervals",
    "bisect_tau_v": "dobcert.search.tau_v", "TauVResult": "dobcert.search.tau_v",
    "stability_map": "dobcert.batch.maps", "MapResult": "dobcert.batch.maps",
    "sweep": "dobcert.batch.sweeps", "SweepResult": "dobcert.batch.sweeps",
    "simulate": "dobcert.systems.simulation", "SimulationResult": "dobcert.systems.simulation",
    "from_control": "dobcert.systems.control", "to_control": "dobcert.systems.control",
    "UncertainTF": "dobcert.model.transfer", "AffinePlantBox": "dobcert.model.affine",
    "stability_margin": "dobcert.search.margin", "MarginResult": "dobcert.search.margin",
    "recovery_gains": "dobcert.search.recovery", "RecoveryResult": "dobcert.search.recovery",
    "recovery_sweep": "dobcert.search.recovery", "RecoverySweep": "dobcert.search.recovery",
    "certify_recovery": "dobcert.certificates.recovery_certificate",
    "verify_recovery": "dobcert.certificates.recovery_certificate",
    "RecoveryCertificate": "dobcert.certificates.recovery_certificate",
}

#: lazy names that are modules themselves
_LAZY_MODULES = {"examples": "dobcert.model.examples"}

__all__ = [
    "examples", "DobcertError", "ModelError", "ConfigError", "SolverFailure", "VerificationError",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name == "__version__":  # package metadata: read on first use (importlib.metadata is not free)
        from dobcert.core.log import version

        value: Any = version()
    elif name in _LAZY_MODULES:
        value = importlib.import_module(_LAZY_MODULES[name])
    elif name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    else:
        raise AttributeError(f"module 'dobcert' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


#: Modules that moved to another layer, by old dotted path (issue 27: the batch runner left
#: ``search/`` for ``batch/``; the certificate modules left ``lmi/`` for ``certificates/``; the
#: argument checks left ``model/`` for ``core/``, since every layer reads them). The
#: old paths keep working, on first use, as the very same module object, so that
#: ``from dobcert.search.maps import stability_map`` or ``from dobcert.lmi.certificate import
#: Certifier`` and a monkeypatch of either path agree. An old path names the module that holds
#: its old contents: ``dobcert.lmi.certificate`` (the Certifier) is
#: ``dobcert.certificates.certifier``, and ``dobcert.lmi.record`` (the Certificate) is
#: ``dobcert.certificates.certificate``. The alias lives here, in the facade that sits above
#: every layer (Python imports it before any ``dobcert.search.*`` or ``dobcert.lmi.*``), and not
#: in the lower package: a layer imports nothing of the layers above it, not even lazily
#: (tests/integration/test_layers.py). New code uses the new paths.
_MOVED = {
    **{f"dobcert.search.{name}": f"dobcert.batch.{name}"
       for name in ("checkpoints", "executors", "jobs", "maps", "records", "scheduler", "sweeps")},
    **{f"dobcert.lmi.{old}": f"dobcert.certificates.{new}"
       for old, new in (("certificate", "certifier"), ("record", "certificate"), ("certfile", "files"),
                        ("verification", "verify"), ("partition", "partition"),
                        ("recovery_certificate", "recovery_certificate"), ("shortcuts", "shortcuts"))},
    "dobcert.model.validate": "dobcert.core.validate",  # read by every layer, so it sits in the lowest
}


class _MovedModules:
    """Import hook (finder and loader) that resolves an old path of :data:`_MOVED` to its module.

    Consulted only after the ordinary finders found no file under the old path. The loader
    hands the import system the module under the new path (importing it if need be); the
    import system then sets ``__spec__`` to the alias's spec, which :meth:`exec_module` puts
    back.
    """

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name not in _MOVED:
            return None
        from importlib.machinery import ModuleSpec

        return ModuleSpec(name, cast(Any, self))  # a Loader by duck typing (importlib.abc costs start-up)

    def create_module(self, spec: Any) -> Any:
        module = importlib.import_module(_MOVED[spec.name])
        spec.loader_state = module.__spec__
        return module

    def exec_module(self, module: Any) -> None:
        module.__spec__ = module.__spec__.loader_state  # the module's own spec, not the alias's


if not any(isinstance(finder, _MovedModules) for finder in sys.meta_path):
    sys.meta_path.append(_MovedModules())
