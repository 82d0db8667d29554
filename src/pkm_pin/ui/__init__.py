"""The user interface: the command line, plots, the meshcat replay. The only layer that imports
matplotlib, meshcat or tqdm."""
