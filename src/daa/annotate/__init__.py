"""Automated dual-action annotation: train on a labelled fraction, label the rest, score it."""
