"""Contact models (PCWF, SFC) and the contact set of a grasp."""

from .base import ContactModel
from .contact_set import ContactSet
from .pcwf import PointContactWithFriction
from .registry import CONTACT_MODELS
from .sfc import SoftFingerContact

__all__ = ["CONTACT_MODELS", "ContactModel", "ContactSet", "PointContactWithFriction", "SoftFingerContact"]
