"""Motion capture: BVH in and out, skeletons, forward kinematics, resampling, units."""

from .errors import ArtifactError, BVHError, ConfigError, SkulkError
from .skeleton import Clip, Skeleton, forward_kinematics

__all__ = [
    "ArtifactError",
    "BVHError",
    "Clip",
    "ConfigError",
    "Skeleton",
    "SkulkError",
    "forward_kinematics",
]
