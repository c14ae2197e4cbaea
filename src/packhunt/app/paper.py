"""The paper's own numbers (Wang et al. 2023), copied from its Tables 3-5 and §4.3: what the report and the
benchmarks set our results beside. Nothing here is computed."""

PAPER_ACCELS = (0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9)
"""the enemy a_max of Tables 4 and 5 [m/s^2]."""
PAPER_TABLE3 = {"original": 0.89, "bio": 0.97}  # final success after 45,000 training episodes
PAPER_TABLE4 = dict(zip(PAPER_ACCELS, (0.97, 0.97, 0.90, 0.88, 0.78, 0.63, 0.50, 0.36, 0.10, 0.02)))  # attack group
PAPER_TABLE5 = dict(zip(PAPER_ACCELS, (1.00, 1.00, 0.96, 0.96, 0.95, 0.94, 0.91, 0.82, 0.69, 0.53)))  # swarm of 12
PAPER_GROUP_DEMO_TIME_S = 26.0  # §4.3, Figures 20/21
PAPER_SWARM_DEMO_TIME_S = 47.0  # §4.3, Figures 22/23
