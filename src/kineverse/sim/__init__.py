"""The simulation layer: a MuJoCo physics simulation of the models (robot velocity-controlled,
objects pushed for real), publishing joint states and noisy pose observations. Needs
``pip install 'kineverse[sim]'``."""
