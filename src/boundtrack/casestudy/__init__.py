"""The case study of Section 4.5: reaching a walking person with a laser, scan-differencing detection,
EKF-SLAM and a Monte-Carlo arc planner, all feeding the constrained tracker (Section 4.5).

Pure numerics: no I/O, no printing, no plotting; randomness only from generators passed in.
"""

from boundtrack.casestudy.campaign import CampaignResult, aggregate, episode_rngs, run_campaign
from boundtrack.casestudy.episode import STAGES, EpisodeConfig, EpisodeResult, FaultConfig, nees, run_episode
from boundtrack.casestudy.world import BUILTINS, World, builtin

__all__ = ["BUILTINS", "STAGES", "CampaignResult", "EpisodeConfig", "EpisodeResult", "FaultConfig", "World",
           "aggregate", "builtin", "episode_rngs", "nees", "run_campaign", "run_episode"]
