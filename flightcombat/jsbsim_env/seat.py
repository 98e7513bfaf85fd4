"""What one aircraft knows at a decision step: the engagement seen from its seat.

Observations, rewards, terminations and opponents all read a :class:`SeatView`; none of
them touches the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

from flightcombat.jsbsim_env.geometry import Geometry
from flightcombat.jsbsim_env.profiles import AircraftProfile
from flightcombat.jsbsim_env.simulator import AircraftState


@dataclass(slots=True)
class SeatView:
    """The engagement from one seat. ``geometry`` is the target seen from own aircraft;
    ``target_geometry`` is own aircraft seen from the target (its AA/ATA of us)."""

    own: AircraftState
    target: AircraftState
    geometry: Geometry
    target_geometry: Geometry
    own_profile: AircraftProfile
    target_profile: AircraftProfile
    own_health: float
    target_health: float
    own_rounds_fraction: float
    target_rounds_fraction: float
    time_s: float
    #: Trimmed throttle command at the start condition (scripted pilots hold it).
    own_trim_throttle_cmd: float = 0.0
    #: True on the step this seat's gun fired / was hit.
    own_fired: bool = False
    own_hit: bool = False
    #: The (validated, clipped) action this seat flew in the step that led here; at reset the
    #: neutral trimmed action (trim throttle, stick and pedals centred, brake shut).
    own_last_action: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
