"""The contact models by scenario name."""

from __future__ import annotations

from .base import ContactModel
from .pcwf import PointContactWithFriction
from .sfc import SoftFingerContact

CONTACT_MODELS: dict[str, ContactModel] = {
    "pcwf": PointContactWithFriction(),
    "sfc": SoftFingerContact(),
}
