"""Physical constants, the wheel order and the limits every schema shares: the friction
range, step sizes, episode length, speeds, distances, and the sizes of lists, integers
and files a config may hold."""

from __future__ import annotations

GRAVITY_MPS2 = 9.81
MU_MAX = 1.5
"""Largest road friction coefficient accepted anywhere (racing slicks on dry asphalt reach ~1.5)."""
MU_MIN = 0.05
"""The lowest road friction accepted (polished wet ice is ~0.05; below it the car cannot be steered
and the 2-DOF reference's μ g underflows to nothing)."""
WHEELS = ("fl", "fr", "rl", "rr")
"""Wheel order everywhere (index 0..3; docs/design.md §3)."""
MIN_PLANT_DT_S = 1e-4
"""Smallest plant step [s]: 0.1 ms resolves the fastest plant mode (the wheel's slip dynamics,
~5 ms at walking speed) twenty times over; smaller steps only multiply the work per control step."""
MAX_SUBSTEPS = 100
"""Largest number of plant sub-steps per control step (``control_dt_s / plant_dt_s``; 10 in the
shipped scenarios): one env step stays below ~10 ms of compiled work, so a step always returns."""
MAX_DURATION_S = 2000.0
"""Longest episode [s] (the manoeuvres run 8-35 s, the WLTC 1800 s)."""
MAX_STEPS = 200_000
"""Most control steps per episode (``max_duration_s / control_dt_s``): the time history is
allocated for every step (~100 MB at this count; the WLTC takes 180,000)."""
MAX_SPEED_KMH = 250.0
"""Fastest reference speed [km/h]: above any passenger car's maneuvering speed (the default
motors' top speed is 189 km/h)."""
MAX_SECTION_M = 2000.0
"""Longest section of a double lane change [m] (the shipped ones are 12-62 m)."""
MAX_LENGTH_M = 30_000.0
"""Longest straight path and farthest road-segment station [m] (the path is sampled every 0.1 m)."""
MAX_ROAD_HALF_WIDTH_M = 50.0
"""Largest lateral distance from the path [m]: offsets, lanes, the road edge (a 100 m wide pad)."""
MAX_ITEMS = 1000
"""Longest list in a configuration (road segments, suites); a longer one is refused before it is
converted."""
MAX_YAML_BYTES = 1_000_000
"""Largest config file read (the shipped ones are below 10 kB)."""
MAX_YAML_DEPTH = 32
"""Deepest nesting of mappings and lists in a config file (the top-level mapping is level 1). The
deepest shipped file nests 6 levels (a suite: ``entries``, an entry, its ``env_kwargs``, their
``scenario_overrides``, a section); the deepest an agent file's schema reaches (an env id's
``env_kwargs.randomize.fault.time_s``) is 6 too. 32 leaves five times that, and
keeps the YAML composer, which recurses a few Python frames per level, far below Python's stack
limit (a kilobyte of 500 levels would exhaust it)."""
MAX_INT = 2**53
"""Largest integer a config accepts (exact as a float; every integer field has far smaller bounds)."""
