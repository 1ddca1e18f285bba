"""What X-Plane sends, per version: DATA set indices, slot names, datarefs.

**DATA sets.**  Sets 0-15, 20, 21 and 25 keep their index in X-Plane 9 to 12; the
rows between moved when X-Plane 10 dropped set 16 (angular accelerations) of X-Plane
9 and added the magnetic compass at 19:

=================================  ====  =====  =====  =====
content                            XP9   XP10   XP11   XP12
=================================  ====  =====  =====  =====
times                              1     1      1      1
speeds                             3     3      3      3
Mach, VVI, g-load                  4     4      4      4
joystick elevator/aileron/rudder   8     8      8      8
flight-control deflections         11    11     11     11
trim, flaps, slats, speedbrakes    13    13     13     13
angular velocities                 17    16     16     16
pitch, roll, headings              18    17     17     17
angle of attack, sideslip, paths   19    18     18     18
latitude, longitude, altitude      20    20     20     20
local position and velocity        21    21     21     21
throttle command                   25    25     25     25
=================================  ====  =====  =====  =====

Sources: OpenPilot ``ground/openpilotgcs/src/plugins/hitl/xplanesimulator9.h`` and
``xplanesimulator10.h`` (X-Plane 9 and 10 lists), the Wireshark dissector
Avacee/XPlane-Wireshark-Dissector-C ``packet-xplane.c`` (X-Plane 11 slot meanings),
ArduPilot ``libraries/SITL/SIM_XPlane.cpp`` (the same indices for 11 and 12; X-Plane
12's angular velocities are P, Q, R in deg/s where 11 sends Q, P, R in rad/s).

**Slot names** are the ``Data.txt`` header cells (``name,unit``, each padded with ``_``
to 5 characters) of X-Plane 9, the paper's version, which ``pilotmodel.io.read_xplane``
looks for (``__alt,ftmsl``, ``_elev,yoke1``...).  X-Plane 11/12 name some cells
differently in their own files (``_elev,stick`` for ``_elev,yoke1``); the recorder
writes the X-Plane 9 names for every version so that one reader reads them all.
Cells not seen in a real X-Plane file (local position, set 21) follow the same
convention and say so in :data:`DERIVED_NAMES`; an unknown set's slots are named
``_dNNN,___sK``.

**Datarefs** (RREF subscriptions, DREF writes), from the DataRefs.txt lists of X-Plane
10.41 (der-On/X-Plane-Dataref-Search ``dist/DataRefs.txt``) and 12.1.0
(alx0408/XP12-LUA ``DataRefs.txt``): see :data:`DATAREF_CHANNELS` and the constants below.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from ..errors import ParameterError

__all__ = [
    "DATAREF_CHANNELS",
    "DERIVED_NAMES",
    "FT_PER_M",
    "LOCAL_Y",
    "OVERRIDE_JOYSTICK",
    "OVERRIDE_PITCH",
    "VERSIONS",
    "YOKE_PITCH",
    "DatarefChannel",
    "data_index",
    "slot_names",
]

#: X-Plane versions whose DATA tables are known.
VERSIONS = (9, 10, 11, 12)
#: Feet in a metre (exact: 1 ft = 0.3048 m).
FT_PER_M = 1.0 / 0.3048

#: OpenGL-frame vertical position, m (double, writable): written to displace the aircraft.
LOCAL_Y = "sim/flightmodel/position/local_y"
#: Pitch axis of the joystick/yoke, -1 full down ... +1 full up (writable under an override).
YOKE_PITCH = "sim/joystick/yoke_pitch_ratio"
#: Override of the pitch axis only (int bool); then ``YOKE_PITCH`` may be written.
OVERRIDE_PITCH = "sim/operation/override/override_joystick_pitch"
#: Override of stick, yoke, pedals (int bool).
OVERRIDE_JOYSTICK = "sim/operation/override/override_joystick"

_N = None
_TIMES = ("_real,_time", "_totl,_time", "missn,_time", "timer,_time", _N, "_zulu,_time", "local,_time",
          "hobbs,_time")
_SPEEDS = ("_Vind,_kias", "_Vind,_keas", "Vtrue,_ktas", "Vtrue,_ktgs", _N, "_Vind,__mph", "Vtrue,mphas",
           "Vtrue,mphgs")
_MACH = ("_Mach,ratio", _N, "__VVI,__fpm", _N, "Gload,norml", "Gload,axial", "Gload,_side", _N)
_JOY = ("_elev,yoke1", "ailrn,yoke1", "ruddr,yoke1", _N, _N, _N, _N, _N)
_SURF = ("_elev,_surf", "ailrn,_surf", "ruddr,_surf", _N, _N, _N, _N, _N)
_TRIM = ("_trim,_elev", "_trim,ailrn", "_trim,ruddr", "_flap,handl", "_flap,postn", "_slat,ratio",
         "sbrak,handl", "sbrak,postn")
_RATES_RAD = ("____Q,rad/s", "____P,rad/s", "____R,rad/s", _N, _N, _N, _N, _N)
_RATES_DEG = ("____P,deg/s", "____Q,deg/s", "____R,deg/s", _N, _N, _N, _N, _N)
_ATT = ("pitch,__deg", "_roll,__deg", "hding,_true", "hding,__mag", _N, _N, _N, _N)
_AOA = ("alpha,__deg", "_beta,__deg", "hpath,__deg", "vpath,__deg", _N, _N, _N, "_slip,__deg")
_POS = ("__lat,__deg", "__lon,__deg", "__alt,ftmsl", "__alt,ftagl", "___on,runwy", "__alt,__ind",
        "__lat,south", "__lon,_west")
_LOCAL = ("____X,____m", "____Y,____m", "____Z,____m", "___vX,__m/s", "___vY,__m/s", "___vZ,__m/s",
          "_dist,___ft", "_dist,___nm")
_THRO = tuple(f"thro{k},_part" for k in range(1, 9))

#: Cells named here by the Data.txt convention without a real file to confirm them.
DERIVED_NAMES = frozenset(_LOCAL + _THRO[1:] + ("_slat,ratio", "sbrak,handl", "sbrak,postn"))

_COMMON = {1: _TIMES, 3: _SPEEDS, 4: _MACH, 8: _JOY, 11: _SURF, 13: _TRIM, 20: _POS, 21: _LOCAL, 25: _THRO}
_TABLES: Mapping[int, Mapping[int, tuple[str | None, ...]]] = MappingProxyType({
    9: MappingProxyType({**_COMMON, 17: _RATES_RAD, 18: _ATT, 19: _AOA}),
    10: MappingProxyType({**_COMMON, 16: _RATES_RAD, 17: _ATT, 18: _AOA}),
    11: MappingProxyType({**_COMMON, 16: _RATES_RAD, 17: _ATT, 18: _AOA}),
    12: MappingProxyType({**_COMMON, 16: _RATES_DEG, 17: _ATT, 18: _AOA}),
})
_CONTENT = {"times": 1, "speeds": 3, "mach_vvi_g": 4, "joystick": 8, "surfaces": 11, "trim": 13,
            "rates": {9: 17, 10: 16, 11: 16, 12: 16}, "attitude": {9: 18, 10: 17, 11: 17, 12: 17},
            "aoa": {9: 19, 10: 18, 11: 18, 12: 18}, "position": 20, "local": 21, "throttle": 25}

def _check_version(version: int) -> int:
    if version not in _TABLES:
        raise ParameterError(f"X-Plane version must be one of {', '.join(map(str, VERSIONS))}, "
                             f"got {version!r}")
    return int(version)


def data_index(content: str, version: int) -> int:
    """The DATA set index of a content (``"attitude"``, ``"position"``...) in an X-Plane version.

    Examples
    --------
    >>> data_index("attitude", 9), data_index("attitude", 12), data_index("position", 9)
    (18, 17, 20)
    """
    v = _check_version(version)
    try:
        entry = _CONTENT[content]
    except KeyError:
        raise ParameterError(f"DATA content must be one of {', '.join(_CONTENT)}, got {content!r}") from None
    return int(entry[v]) if isinstance(entry, dict) else int(entry)  # type: ignore[call-overload]


def slot_names(index: int, version: int) -> tuple[str | None, ...]:
    """Data.txt header cells of the 8 slots of a DATA set (None: no quantity in that slot).

    Examples
    --------
    >>> slot_names(20, 11)[:3]
    ('__lat,__deg', '__lon,__deg', '__alt,ftmsl')
    >>> slot_names(35, 11)[0]
    '_d035,___s1'
    """
    table = _TABLES[_check_version(version)]
    if index in table:
        return table[index]
    return tuple(f"_d{index:03d},___s{k}" for k in range(1, 9))


@dataclass(frozen=True, kw_only=True, slots=True)
class DatarefChannel:
    """A dataref subscribed by RREF, with the Data.txt cell it is recorded under.

    ``value_in_cell = value * scale`` (e.g. metres -> feet).
    """

    dataref: str
    cell: str
    scale: float = 1.0


#: Datarefs the recorder subscribes to with ``--rref`` (types and units: DataRefs.txt of
#: X-Plane 10.41 and 12.1.0).  The time is total running time, the altitude the true
#: elevation (m MSL), the yoke the joystick pitch ratio (+1 full aft).
DATAREF_CHANNELS: tuple[DatarefChannel, ...] = (
    DatarefChannel(dataref="sim/time/total_running_time_sec", cell="_totl,_time"),
    DatarefChannel(dataref="sim/flightmodel/position/elevation", cell="__alt,ftmsl", scale=FT_PER_M),
    DatarefChannel(dataref=YOKE_PITCH, cell="_elev,yoke1"),
    DatarefChannel(dataref="sim/flightmodel2/wing/elevator1_deg[0]", cell="_elev,_surf"),
    DatarefChannel(dataref="sim/flightmodel/position/true_theta", cell="pitch,__deg"),
    DatarefChannel(dataref="sim/flightmodel/position/indicated_airspeed", cell="_Vind,_kias"),
    DatarefChannel(dataref="sim/flightmodel/position/vh_ind_fpm", cell="__VVI,__fpm"),
    DatarefChannel(dataref=LOCAL_Y, cell="____Y,____m"),
)
