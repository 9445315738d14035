"""Data in: the :class:`Recording` container, the built-in simulator and the camera overlay."""

from ._mechanisms import (
    MECHANISMS,
    VIEW_HALF_ANGLES,
    CameraMechanism,
    EdgeOfView,
    PedalFreeze,
    PreparatorySlowdown,
    Recentre,
    Reframe,
    Unprompted,
    default_scenario,
    edge_distance,
    view_coordinates,
)
from ._overlay import OVERLAY_SCENARIOS, overlay_camera
from ._recording import ARM_CHANNELS, Recording, raw_channel_names
from ._simulator import MOVEMENTS_PER_10_MIN, TASKS, simulate_recordings
from ._traits import draw_surgeon_traits

__all__ = [
    "ARM_CHANNELS",
    "MECHANISMS",
    "MOVEMENTS_PER_10_MIN",
    "OVERLAY_SCENARIOS",
    "TASKS",
    "VIEW_HALF_ANGLES",
    "CameraMechanism",
    "EdgeOfView",
    "PedalFreeze",
    "PreparatorySlowdown",
    "Recentre",
    "Recording",
    "Reframe",
    "Unprompted",
    "default_scenario",
    "draw_surgeon_traits",
    "edge_distance",
    "overlay_camera",
    "raw_channel_names",
    "simulate_recordings",
    "view_coordinates",
]
