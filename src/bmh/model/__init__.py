"""Model definition: TOML data -> validated, frozen, SI specs."""

from bmh.model.load import (
    BUILTIN_ENVIRONMENTS,
    BUILTIN_MODELS,
    load_case,
    load_environment,
    load_model,
)
from bmh.model.spec import (
    BodySpec,
    ContactLawSpec,
    EnvironmentSpec,
    JointSpec,
    ModelSpec,
    Parameter,
    PlaneSpec,
    PointSpec,
    PulseSpec,
    SurfaceSpec,
)

__all__ = [
    "BUILTIN_ENVIRONMENTS",
    "BUILTIN_MODELS",
    "BodySpec",
    "ContactLawSpec",
    "EnvironmentSpec",
    "JointSpec",
    "ModelSpec",
    "Parameter",
    "PlaneSpec",
    "PointSpec",
    "PulseSpec",
    "SurfaceSpec",
    "load_case",
    "load_environment",
    "load_model",
]
