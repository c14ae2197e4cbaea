"""Pictures of an episode: trajectory and state-curve figures (Figures 20-23) and animated GIFs (Videos S1/S2)."""
