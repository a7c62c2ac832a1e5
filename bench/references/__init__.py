"""Straightforward reference implementations: obviously correct, deliberately unoptimised.

They are what the project's fast paths are measured against, and tests check that both give
the same results on small inputs, so that every ratio compares like with like.
"""
