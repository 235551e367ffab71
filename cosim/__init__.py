"""quattro-cosim: co-simulation of leg-observation visual servoing of the Adept Quattro."""
__version__ = "0.1.0"
