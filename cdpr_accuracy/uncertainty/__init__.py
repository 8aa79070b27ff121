"""Step 1 (the walk over status codes) and step 2 (the verification of the extrema)."""
