"""MAPPO with a centralised critic: config, networks, losses, the jitted trainer, checkpoints."""
