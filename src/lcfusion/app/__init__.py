"""Application layer: configuration, the composition root, the pipeline, missions and the CLI."""
