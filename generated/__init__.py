"""Generated per-robot code. Written only by the generator."""
