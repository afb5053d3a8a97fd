"""The application: the tifluid command (cli), the live window (viewer)."""
