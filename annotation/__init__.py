"""The annotation web app (issue 13): people mark risk regions on a set's scenes in a browser.

``annotation.scenes`` loads what is shown (RGB, and the model's maps for review sessions),
``annotation.store`` keeps ``$HOME/annotations/<set>/annotations.jsonl`` (DESIGN §7; atomic
rewrite under a lock), ``annotation.regions`` checks polygons and turns brush strokes into them,
``annotation.app`` is the FastAPI app and its JSON API, ``annotation.server`` runs it with uvicorn,
``annotation.status`` summarises a set (annotators, scenes done, Fleiss' κ). Details: docs/annotation.md.
"""
