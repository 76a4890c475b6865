"""Site configuration: pydantic models (``extra="forbid"``) and a loader that names every error by its path."""
from .capture import CaptureParams
from .loader import ConfigError, format_errors, load_site, site_from_dict
from .notify import Contact, Escalation, NotifyConfig
from .rules import FallRule, Rules, Zone
from .site import Bounds, BusConfig, Calibration, CameraConfig, Room, Site
from .tracker import TrackerParams

__all__ = [
    "Bounds", "BusConfig", "Calibration", "CameraConfig", "CaptureParams", "ConfigError", "Contact",
    "Escalation", "FallRule", "NotifyConfig", "Room", "Rules", "Site", "TrackerParams", "Zone",
    "format_errors", "load_site", "site_from_dict",
]
