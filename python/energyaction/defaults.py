"""The sandbox's evaluated defaults, one home for each (no imports: every layer may use it).

How each value was chosen is in docs/results/README.md (held-out tuning seeds, never the tables'):

- ``GAMMA_MAX``: peak coordination guidance gamma(s) of the guided methods.
- ``EE_WEIGHT``: fixed guidance weight of the hand-clearance term ``ee`` (GammaSchedule.fixed_weights).
- ``FLOW_STEPS``: flow-Euler steps of the fixed-step methods (held-out sampling error).
- ``ALG_K_MIN``: fewest steps of Algorithms 1-2 (``EnergyAwareParams.k_min``; 1 is the paper's).
- ``ALG_TAU_LOW_QUANTILE``: calibration quantile used as tau_low (None: the calibrated one).
- ``PRIOR_UNTIL``: largest s at which the composed methods use the bimanual prior (1: the paper's).
"""

GAMMA_MAX = 0.03
EE_WEIGHT = 1000.0
FLOW_STEPS = {"joint": 20, "independent": 20, "composed": 50}
ALG_K_MIN = 30
ALG_TAU_LOW_QUANTILE = None
PRIOR_UNTIL = 1.0
