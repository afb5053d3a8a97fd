"""The application: the tifluid command, the run folder (runner), the live window (viewer)."""
