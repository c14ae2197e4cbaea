"""Pictures of an episode: trajectory and state-curve figures (Figures 20-23), animated GIFs (Videos S1/S2) and a
self-contained HTML page that plays it in a browser (``viz.html``)."""
