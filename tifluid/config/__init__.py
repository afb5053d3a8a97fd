"""Configuration: the preset schema, preset loading and overrides, argument checks."""
