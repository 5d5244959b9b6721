"""The game as an application: the windowed loop (``fightdemo play``), offscreen recording (``fightdemo record``), the
designer panel and HUD."""
