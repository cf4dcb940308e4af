"""Live flight: a run paced to the wall clock, changed while it flies, watched and recorded."""
