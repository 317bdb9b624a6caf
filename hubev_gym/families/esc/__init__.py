"""The ESC sine-with-dwell test (FMVSS No. 126 / UN R140 Annex 3) as a scenario family.

- :mod:`hubev_gym.maneuvers.steering`: the open-loop handwheel programs and the amplitude series;
- :mod:`hubev_gym.families.esc.sis`: the slowly increasing steer that finds the unit angle A on the plant;
- :mod:`hubev_gym.families.esc.criteria`: the yaw-rate ratios, the lateral displacement and the pass flag
  (family ``sine_with_dwell`` of :mod:`hubev_gym.criteria`);
- :mod:`hubev_gym.families.esc.figure`: handwheel angle, yaw rate and κ_c against time;
- :mod:`hubev_gym.families.esc.series`: a policy over the whole amplitude series (``python -m
  hubev_gym.families.esc.series``).
"""

from hubev_gym.criteria import Family, FamilySummary, SummaryPart, register_family
from hubev_gym.families.esc.criteria import SineWithDwellCriteria
from hubev_gym.families.esc.sis import reference_angle_deg

SINE_WITH_DWELL = register_family(Family(
    name="sine_with_dwell", module=__name__,
    doc="the ESC sine with dwell (FMVSS No. 126 / UN R140): open-loop steering, yaw-rate ratios",
    criteria=SineWithDwellCriteria, prefix="esc_",
    summary=FamilySummary("largest amplitude passed (× A)",
                          (SummaryPart("largest_passed", "esc_amplitude_factor", "{:.1f}"),)),
    calibrations={"sine_with_dwell": reference_angle_deg},
    figure="hubev_gym.families.esc.figure:esc_figure"))
