"""Applications built from the layers: the programs of the full kitchen system (tracker node,
tidy-up behaviour) and the thesis' experiments. Nothing below imports this package."""
