"""tifluid: liquids in zero gravity, after Somlo's "Simulating Fluids in Zero Gravity"."""
__version__ = "0.1.0"
