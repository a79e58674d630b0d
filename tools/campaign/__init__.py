"""Stress campaigns: many closed-loop runs over sampled and gridded config factors (DESIGN §10).

A campaign is a YAML spec (:mod:`.spec`): a base config, factors (any config key, sampled by a
Latin hypercube or crossed as a grid), repetitions with derived seeds and a duration. Its
scenarios run on a local process pool or on Ray (:mod:`.engine`, one task function for both),
their metrics (:mod:`.metrics`, one function of the closed-loop result) go to an SQLite database
in the campaign directory (:mod:`.store`), and :mod:`.report` turns that table into plots and a
Markdown report. ``yoyo campaign`` (:mod:`.cli`) is the command line.
"""

from yoyo.tools.campaign.metrics import METRIC_COLUMNS, scenario_metrics
from yoyo.tools.campaign.spec import CampaignSpec, Scenario, SpecError, load_spec, plan

__all__ = ["CampaignSpec", "Scenario", "SpecError", "load_spec", "plan", "METRIC_COLUMNS",
           "scenario_metrics"]
