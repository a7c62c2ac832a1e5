"""Evaluation against human annotation: annotation files, reference maps, agreement, metrics."""
