"""Generated demo data: synthetic NEISS-style exports, rendered NYU-style scenes, simulated annotators.

Nothing here is real data; the demo and the report say so wherever it is used.
"""
