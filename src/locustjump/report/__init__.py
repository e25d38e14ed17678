"""Pictures of a run: video, filmstrip, trajectory locus, fitness curves, HTML page."""
