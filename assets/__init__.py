"""Hand-written MJCF assets (installed as ``swarm_clean.assets``)."""
