"""Step 1 (the walk over status codes) and step 2 (the verification of the extrema):
docs/method.md §6, §8, §9.
"""
