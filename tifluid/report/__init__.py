"""Reports: presets run side by side into report.html / .md / .json (compose), their pages,
the physics and wall sections, and the runs behind them."""
