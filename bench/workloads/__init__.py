"""Generated workloads: NYU-size frames, batches of scene graphs, resampled NEISS exports."""
