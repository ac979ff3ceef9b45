"""Physical constants and the plant's place on Earth: the one source of every such number.

The plant's own gravity and air density are NOT here: they are the configuration's
``environment.g_mps2`` (9.81) and ``environment.rho_kgpm3`` (1.22), the paper's Table I, and
the aerodynamics, the accelerometer and the pitot all use those. What is here is what the
configuration does not describe: the International Standard Atmosphere (which defines its
own standard gravity, 9.80665, and gives a sea-level density of 1.225 that the plant does
not use), the Earth's radius for the flat-Earth position, the home location and the
Earth's magnetic field there.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Standard gravity g0 (m/s^2): the ISA's and MAVLink's milli-g unit, not the plant's g.
STANDARD_GRAVITY_MPS2 = 9.80665

#: One foot (m): MIL-F-8785C gives its wind and turbulence scales in feet.
FT_M = 0.3048

#: ISA sea-level static pressure (hPa).
ISA_P0_HPA = 1013.25
#: ISA sea-level temperature (K).
ISA_T0_K = 288.15
#: ISA temperature lapse rate in the troposphere (K/m).
ISA_LAPSE_KPM = 0.0065
#: Molar mass of dry air (kg/mol).
AIR_MOLAR_MASS_KGPMOL = 0.0289644
#: Universal gas constant (J/(mol K)).
GAS_CONSTANT_JPMOLK = 8.3144598
#: Exponent g0 M / (R L) of the ISA pressure law, about 5.2559.
ISA_EXPONENT = STANDARD_GRAVITY_MPS2 * AIR_MOLAR_MASS_KGPMOL / (GAS_CONSTANT_JPMOLK * ISA_LAPSE_KPM)
#: 0 degrees Celsius in kelvin.
ZERO_CELSIUS_K = 273.15

#: Mean Earth radius (m) of the flat-Earth geodetic position.
EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True, slots=True)
class Home:
    """Where the runway starts: PX4 SITL's default home (PX4_HOME_LAT/LON/ALT, Zurich).

    Attributes
    ----------
    lat_deg, lon_deg : float
        Geodetic latitude and longitude (deg).
    alt_amsl_m : float
        Elevation of the runway above mean sea level (m).
    """

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_amsl_m: float = 488.0


#: The default home.
HOME = Home()

#: Earth's magnetic field at :data:`HOME` in NED (gauss): WMM at Zurich, 0.48 G,
#: inclination 63.4 deg, declination 2.6 deg E. PX4's EKF2 checks the field against its own
#: WMM table, so a new home needs its own field.
EARTH_FIELD_NED_GAUSS: tuple[float, float, float] = (0.2148, 0.0098, 0.4292)
