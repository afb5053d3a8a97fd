"""Files and formats: atomic writes and folder locks, PNG/MP4 frames, Surface Evolver datafiles,
mesh files; progress on stderr."""
